# ct_vlm: the OpenAI-compatible VLM client — the concept-labelling prompt, the validation of
# its answers, the chat-completions transport (cpp-httplib, TLS through OpenSSL) and the
# per-image retry loop. Knows no store and no service: the labeler service drives it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
add_library(ct_vlm label_prompt.cc label_reply.cc chat_client.cc image_labeler.cc)
target_link_libraries(ct_vlm
  PUBLIC ct_source_tree absl::status absl::statusor nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::CPPHTTPLIB absl::strings)

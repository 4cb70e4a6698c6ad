# ct_vlm: the OpenAI-compatible VLM client — the chat-completions transport (cpp-httplib, TLS
# through OpenSSL), the shared ask-and-check retry loop, the concept-labelling prompt and the
# validation of its answers, the concept-set proposal and the VLM-policy baseline. Knows no store
# and no service: the labeler service, ctree and the experiment drive it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
add_library(ct_vlm reply_json.cc label_prompt.cc label_reply.cc chat_client.cc ask.cc image_labeler.cc
  concept_proposal.cc skill_policy.cc)
target_link_libraries(ct_vlm
  PUBLIC ct_source_tree ct_concept_set absl::status absl::statusor nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::CPPHTTPLIB absl::strings)

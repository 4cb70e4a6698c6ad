ct_add_test(NAME vlm_client_test SOURCES label_reply_test.cc chat_client_test.cc concept_proposal_test.cc skill_policy_test.cc
  LIBS ct_vlm PkgConfig::CPPHTTPLIB nlohmann_json::nlohmann_json absl::strings LABELS unit)

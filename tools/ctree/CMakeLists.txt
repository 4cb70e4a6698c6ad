add_executable(ctree main.cc args.cc tree_commands.cc)
target_link_libraries(ctree PRIVATE ct_model ct_tree ct_util absl::strings absl::str_format nlohmann_json::nlohmann_json)

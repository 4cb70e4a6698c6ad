add_library(ct_util csv.cc sha256.cc)
target_link_libraries(ct_util PUBLIC ct_source_tree absl::status absl::statusor absl::strings)

# The annotation store: SQLite adapter, schema + migrations, typed Store over the v1 protos,
# episode-directory import (through ct_recording's reader, checked against the store's own
# tasks). No gRPC and no simulator here (services/store/ wraps it).
find_package(SQLite3 REQUIRED)
# store.cc (opening, clock, tasks) and one file per aggregate; shared internals in
# store_internal.h / .cc.
add_library(ct_store
  audit.cc
  commands.cc
  concept_sets.cc
  database.cc
  decisions.cc
  durable_writes.cc
  episode_import.cc
  episodes.cc
  frame_files.cc
  label_answers.cc
  labels_features.cc
  models.cc
  schema.cc
  store.cc
  store_internal.cc)
target_link_libraries(ct_store
  PUBLIC ct_proto ct_model_proto SQLite::SQLite3 absl::status absl::statusor absl::synchronization absl::time
  PRIVATE ct_model ct_recording ct_util nlohmann_json::nlohmann_json absl::strings absl::str_format)

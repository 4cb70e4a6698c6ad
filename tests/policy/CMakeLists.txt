# The policy engine without gRPC: per-episode history, dry runs, bounded memory, bad input.
ct_add_test(NAME policy_core_test SOURCES policy_core_test.cc LIBS ct_policy_core LABELS "unit")

#!/usr/bin/env bash
# The project's tests: set-up -> configure -> build -> ctest. Exit code is the tests'.
#   scripts/test.sh                 # everything (build/ in the repository)
#   CT_SANITIZE=1 scripts/test.sh   # ASan + UBSan build in build-asan/
#   CT_SANITIZE=thread CT_BUILD_TARGETS="gateway_core_test gateway_rooms_test ingest_core_test" \
#     CT_TEST_FILTER='gateway_core|gateway_rooms|ingest_core' scripts/test.sh
#                                   # ThreadSanitizer build in build-tsan/ (concurrency tests)
#   CT_BUILD_TARGETS="a b" ...      # build only these targets (default: everything)
#   CT_TEST_FILTER=tree scripts/test.sh   # only tests whose name matches
#   CT_SANITIZER_SUBSET=0 ...       # skip the short ASan + UBSan run that follows a plain run (CI's
#                                   # sanitizer subset: the tree, CSV, ids, image decoding; build-asan/)
#   CT_DOCKER=1 scripts/test.sh     # ... then the compose deployment (scripts/compose-test.sh, as root;
#                                   # about 15 min on a fresh machine, so not in CI's 30 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh

jobs=${CT_JOBS:-$(nproc)}
if [[ ${CT_SANITIZE:-0} == 1 ]]; then
  build=${CT_BUILD_DIR:-build-asan}
  # -O2 -g: the heavy tests (tree parity, concept training) would pass the timeout at -O0
  extra=(-DCT_SANITIZE=ON -DCMAKE_BUILD_TYPE=${CT_BUILD_TYPE:-RelWithDebInfo})
  export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/scripts/lsan.supp}
  export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1}
elif [[ ${CT_SANITIZE:-0} == thread ]]; then
  build=${CT_BUILD_DIR:-build-tsan}
  extra=(-DCT_TSAN=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo)
  export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/scripts/tsan.supp}
else
  build=${CT_BUILD_DIR:-build}
  extra=(-DCMAKE_BUILD_TYPE=${CT_BUILD_TYPE:-RelWithDebInfo})
fi
export CCACHE_DIR=${CCACHE_DIR:-$PWD/.ccache}
cmake -S . -B "$build" -G Ninja -DCT_WERROR=${CT_WERROR:-ON} "${extra[@]}"
read -r -a targets <<< "${CT_BUILD_TARGETS:-}"
if [[ ${#targets[@]} -gt 0 ]]; then
  cmake --build "$build" -j "$jobs" --target "${targets[@]}"
else
  cmake --build "$build" -j "$jobs"
fi
args=(--test-dir "$build" --output-on-failure -j "$jobs" --timeout 600)
[[ -n ${CT_TEST_FILTER:-} ]] && args+=(-R "$CT_TEST_FILTER")
ctest "${args[@]}"
# CI's sanitizer subset, after a plain whole run: the code that parses outside bytes (images,
# CSV) and the tree, under ASan + UBSan (about 2 minutes on 2 cores after the main build).
if [[ ${CT_SANITIZE:-0} == 0 && ${CT_SANITIZER_SUBSET:-1} == 1 && -z ${CT_BUILD_TARGETS:-} && -z ${CT_TEST_FILTER:-} ]]; then
  echo "== the sanitizer subset (ASan + UBSan, build-asan/)"
  CT_SANITIZE=1 CT_SANITIZER_SUBSET=0 CT_BUILD_DIR=build-asan CT_DOCKER=0 \
    CT_BUILD_TARGETS="tree_sklearn_parity_test tree_unit_test tree_diagnosis_test util_csv_test util_lru_cache_test util_uuid_test util_sha256_test image_test" \
    CT_TEST_FILTER='^(tree_|util_|image_test)' "$0"
fi
if [[ ${CT_DOCKER:-0} == 1 ]]; then
  CT_BUILD_DIR=$build scripts/compose-test.sh
fi

#!/usr/bin/env bash
# The project's tests: set-up -> configure -> build -> ctest. Exit code is the tests'.
#   scripts/test.sh                 # everything (build/ in the repository)
#   CT_SANITIZE=1 scripts/test.sh   # ASan + UBSan build in build-asan/
#   CT_TEST_FILTER=tree scripts/test.sh   # only tests whose name matches
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh

jobs=${CT_JOBS:-$(nproc)}
if [[ ${CT_SANITIZE:-0} == 1 ]]; then
  build=${CT_BUILD_DIR:-build-asan}
  extra=(-DCT_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug)
else
  build=${CT_BUILD_DIR:-build}
  extra=(-DCMAKE_BUILD_TYPE=${CT_BUILD_TYPE:-RelWithDebInfo})
fi
export CCACHE_DIR=${CCACHE_DIR:-$PWD/.ccache}
cmake -S . -B "$build" -G Ninja -DCT_WERROR=${CT_WERROR:-ON} "${extra[@]}"
cmake --build "$build" -j "$jobs"
args=(--test-dir "$build" --output-on-failure -j "$jobs" --timeout 600)
[[ -n ${CT_TEST_FILTER:-} ]] && args+=(-R "$CT_TEST_FILTER")
ctest "${args[@]}"

#!/usr/bin/env bash
# libFuzzer on the parsers that take bytes from outside (issue 10): image decode and
# preprocessing, the model file, CSV, episode.json, ingest's camera frames and the gateway's, policy's, store's, concept service's and trainer's request handling. Builds build-fuzz/ with Debian's clang
# (ASan + UBSan + fuzzer coverage), then runs each target for SECONDS on a copy of its corpus
# (tests/fuzz/corpus/<target>/, the seeds in the repository stay as they are).
#
#   scripts/fuzz.sh [SECONDS per target, default 60] [TARGET ...]
#
# Prints, per target, the executions, the corpus size and the findings; exit status 1 when a
# target found a crash, a leak or undefined behaviour (the reproducer is in
# build-fuzz/findings/<target>/). Every loop is bounded by SECONDS.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
[[ "$seconds" =~ ^[0-9]+$ && "$seconds" -gt 0 ]] || { echo "fuzz.sh: SECONDS must be a positive integer, got '$seconds'" >&2; exit 2; }
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=(fuzz_image fuzz_model_file fuzz_csv fuzz_vlm_reply fuzz_episode_json fuzz_ingest_frames fuzz_gateway_requests fuzz_policy_requests fuzz_store_requests fuzz_concept_requests fuzz_trainer_requests)
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ is not installed (apt-get install clang)" >&2; exit 1; }

build=${CT_FUZZ_BUILD_DIR:-build-fuzz}
export CCACHE_DIR=${CCACHE_DIR:-$PWD/.ccache}
mkdir -p "$build"
cmake -S . -B "$build" -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCT_FUZZ=ON -DCT_BUILD_BENCH=OFF -DCT_WERROR=OFF > "$build/configure.log" 2>&1 \
  || { cat "$build/configure.log" >&2; exit 1; }
cmake --build "$build" -j "${CT_JOBS:-$(nproc)}" --target "${targets[@]}"

status=0
printf '%-20s %12s %10s %8s %s\n' target executions exec/s corpus findings
for t in "${targets[@]}"; do
  seeds=tests/fuzz/corpus/${t#fuzz_}
  work=$build/corpus/$t
  findings=$build/findings/$t
  rm -rf "$work" "$findings"
  mkdir -p "$work" "$findings"
  [[ -d "$seeds" ]] && cp -r "$seeds"/. "$work"/
  log=$build/$t.log
  set +e
  (cd "$findings" && "$OLDPWD/$build/fuzz/$t" -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=2048 \
     -timeout=10 "$OLDPWD/$work") > "$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  found=$(find "$findings" -type f | wc -l)
  printf '%-20s %12s %10s %8s %s\n' "$t" "${execs:-0}" "${rate:-0}" "$(ls "$work" | wc -l)" "$found"
  if [[ $rc -ne 0 || $found -ne 0 ]]; then
    status=1
    echo "  $t: exit $rc; see $log and $findings" >&2
    grep -m5 -E 'ERROR|SUMMARY|runtime error' "$log" >&2 || true
  fi
done
exit $status

#!/usr/bin/env bash
# The service-path rows of docs/BENCHMARKS.md (issue 12), on a stack this script starts on
# loopback and stops: training over RPC (features cold, then cached), one robot's decision
# through the whole path with the classic encoder and with ResNet-18 (random weights,
# exported by Debian's python3-torch), robots at 10 Hz through the whole path, the policy
# service alone, and the store's frame rate while robots stream. Each `ctree bench decide`
# run writes its JSON into WORK; scripts/bench.sh reads them.
#
#   scripts/bench_services.sh WORK [--seconds 20] [--robots "8 16 32 48"] [--policy-robots "32 64 96"]
#
# Needs the build's binaries (scripts/bench.sh builds them). About 12 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
[[ $# -ge 1 ]] || { echo "usage: scripts/bench_services.sh WORK [--seconds S] [--robots LIST] [--policy-robots LIST]" >&2; exit 2; }
work=$1; shift
seconds=20
robots="8 16 32 48"
policy_robots="32 64 96"
while [[ $# -gt 0 ]]; do
  case $1 in
    --seconds) [[ ${2:-} =~ ^[1-9][0-9]*$ ]] || { echo "bench_services.sh: --seconds needs a positive integer" >&2; exit 2; }
      seconds=$2; shift 2 ;;
    --robots) robots=$2; shift 2 ;;
    --policy-robots) policy_robots=$2; shift 2 ;;
    *) echo "bench_services.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
build=${CT_BUILD_DIR:-build}
ctree=$build/bin/ctree
task=heat-bread
base=${CT_BENCH_BASE_PORT:-52051}
data=$work/stack
mkdir -p "$work"
sim_pid=""
cleanup() {
  set +e
  [[ -n $sim_pid ]] && kill "$sim_pid" 2>/dev/null && wait "$sim_pid" 2>/dev/null
  $ctree stack down --data "$data" >/dev/null 2>&1
}
trap cleanup EXIT
trap 'exit 130' INT TERM
A=(--data "$data")

echo "== stack on 127.0.0.1:$base.. (store with synchronous=FULL)"
$ctree stack up --data "$data" --base-port "$base" --sync-full > "$work/stack_up.txt"
$ctree store init-task "${A[@]}" --task "$task" > /dev/null
"$build"/bin/sim_controller --gateway "127.0.0.1:$((base + 5))" --ingest "127.0.0.1:$base" \
  --store "127.0.0.1:$((base + 3))" --vlm_listen "127.0.0.1:$((base + 7))" \
  --robot bench-rec --task "$task" --split train --seed 0 --fps 100 --idle_fps 0 \
  > "$data/logs/sim_controller.log" 2>&1 &
sim_pid=$!
for _ in $(seq 1 100); do $ctree robots "${A[@]}" 2>/dev/null | grep -q "^bench-rec .*yes" && break; sleep 0.2; done
echo "== recording 5 training episodes and labelling them (simulated VLM)"
for e in 1 2 3 4 5; do
  $ctree episode run "${A[@]}" --task "$task" --robot bench-rec --mode record --split train --episode-id "bench-train-$e" \
    > "$work/record-$e.txt"
done
$ctree label "${A[@]}" --task "$task" --endpoint "http://127.0.0.1:$((base + 7))/v1" --model sim-vlm-v1 \
  --annotator sim-vlm --rate 50 > "$work/label.txt" 2>&1
kill "$sim_pid" 2>/dev/null; wait "$sim_pid" 2>/dev/null || true; sim_pid=""

timed() {  # timed NAME CMD...: wall seconds of CMD into WORK/NAME.seconds
  local name=$1; shift
  local t0; t0=$(date +%s.%N)
  "$@" > "$work/$name.txt" 2> "$work/$name.progress"
  awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f\n", b - a }' > "$work/$name.seconds"
}
echo "== training over RPC: ResNet-18 (random weights), then the classic encoder cold and cached"
/usr/bin/python3 scripts/export_resnet18.py --random-init 0 --out "$work/resnet18.onnx" > "$work/export.txt" 2>&1
timed train_resnet18 $ctree train "${A[@]}" --task "$task" --steps 1000 --seed 0 --activate \
  --encoder onnx --onnx-model "$(realpath "$work/resnet18.onnx")" --onnx-pooling global --onnx-input-size 224
bench() {  # bench NAME FLAGS...
  echo "   bench decide $*" | cut -c1-120
  local name=$1; shift
  $ctree bench decide "${A[@]}" --task "$task" --duration "$seconds" --json "$work/$name.json" "$@" > "$work/$name.txt" \
    || { cat "$work/$name.txt" >&2; echo "bench_services.sh: bench decide $name failed" >&2; }
}
bench decide_resnet18_1 --robots 1
timed train_cold $ctree train "${A[@]}" --task "$task" --steps 1000 --seed 0 --activate
timed train_cached $ctree train "${A[@]}" --task "$task" --steps 1000 --seed 0 --activate
echo "== decisions through the whole path (classic encoder)"
bench decide_classic_1 --robots 1
bench decide_classic_1_unstored --robots 1 --no-store-frames
for n in $robots; do bench "decide_classic_$n" --robots "$n"; done
echo "== the policy service alone"
for n in $policy_robots; do bench "policy_$n" --robots "$n" --policy-only; done
$ctree stack status --data "$data" > "$work/stack_status.txt" 2>&1 || true

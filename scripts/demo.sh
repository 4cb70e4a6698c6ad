#!/usr/bin/env bash
# The main job, end to end on the embedded default (the simulated kitchen):
#   set-up + build -> start the stack and the simulated Panda controller -> record
#   training episodes through the camera path (simulated VLM labels) -> train over RPC (progress bar)
#   -> activate -> evaluation episodes closed-loop through the gateway (the paper's
#   protocol) -> completion-rate table -> report folder (rendered tree, every step's
#   decision path, one diagnosed-and-intervened wrong decision and its counterfactual, audit summary).
#
#   scripts/demo.sh [--task heat-bread | --all] [--quick] [--out out/demo]
#                   [--encoder-onnx MODEL.onnx [--onnx-pooling pyramid|global|flatten] [--onnx-input-size N]]
#
# Without --encoder-onnx the embedded classic encoder (no weights) reads the frames; with it,
# a pretrained ONNX CNN (e.g. ../shared/models/mobilenetv2-12-int8.onnx, or a ResNet-18 from
# scripts/export_resnet18.py), its last feature map pooled as a 1x1 + 2x2 + 3x3 pyramid.
#
# Every process it starts is stopped on exit, Ctrl-C or failure.
set -euo pipefail
cd "$(dirname "$0")/.."

tasks=(heat-bread)
quick=0
out=out/demo
onnx=""
pooling=""
input_size=""
train_flags=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --task) tasks=("$2"); shift 2 ;;
    --all) tasks=(fruits-snacks heat-bread cola coffee); shift ;;
    --quick) quick=1; shift ;;
    --out) out=$2; shift 2 ;;
    --encoder-onnx)
      [[ $# -ge 2 && -f $2 ]] || { echo "demo.sh: --encoder-onnx needs an existing .onnx file, got '${2:-}'" >&2; exit 2; }
      onnx=$(realpath "$2"); shift 2 ;;
    --onnx-pooling) pooling=$2; shift 2 ;;
    --onnx-input-size) input_size=$2; shift 2 ;;
    --train-flags) train_flags=($2); shift 2 ;;  # extra ctree train flags (diagnostics), e.g. "--weight-decay 0.1"
    -h|--help) sed -n 2,16p "$0"; exit 0 ;;
    *) echo "demo.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

if [[ $quick == 1 ]]; then train_eps=2; eval_eps=2; steps=300; else train_eps=5; eval_eps=5; steps=1000; fi

build=${CT_DEMO_BUILD_DIR:-build}
if [[ ${CT_DEMO_NO_BUILD:-0} != 1 ]]; then
  scripts/setup.sh
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  cmake --build "$build" --target ctree store_service concept_service policy_service ingest_service \
    trainer_service gateway_service sim_controller console_service
fi

ctree=$build/bin/ctree
data=$out/var
rm -rf "$out"
mkdir -p "$out/report"
# Ports from a base that is unlikely to clash with a stack already running on the defaults.
base=${CT_DEMO_BASE_PORT:-51051}
sim_pid=""
console_pid=""
cleanup() {
  set +e
  [[ -n $sim_pid ]] && kill "$sim_pid" 2>/dev/null && wait "$sim_pid" 2>/dev/null
  [[ -n $console_pid ]] && kill "$console_pid" 2>/dev/null && wait "$console_pid" 2>/dev/null
  $ctree stack down --data "$data" >/dev/null 2>&1
}
trap cleanup EXIT
trap 'exit 130' INT TERM

wait_robot() {
  for _ in $(seq 1 100); do
    $ctree robots "${A[@]}" 2>/dev/null | grep "^$1 .*yes" >/dev/null && return 0
    sleep 0.2
  done
  echo "demo.sh: the simulated controller '$1' did not connect (see $data/logs/)" >&2
  return 1
}

echo "== starting the stack"
$ctree stack up --data "$data" --base-port "$base"
A=(--data "$data")
# The operator console (docs/CONSOLE.md): the robots, the running episode's decisions and the audit.
"$build"/bin/console_service --listen "127.0.0.1:$((base + 9))" --gateway "127.0.0.1:$((base + 5))" \
  --store "127.0.0.1:$((base + 3))" --policy "127.0.0.1:$((base + 2))" --insecure > "$data/logs/console.log" 2>&1 &
console_pid=$!
echo "== the operator console: open http://127.0.0.1:$((base + 9))/ in a browser while the demo runs"

printf '%-14s %-8s %-10s %-10s %s\n' task history cr_mean cr_std episodes > "$out/report/completion_rates.txt"
for task in "${tasks[@]}"; do
  echo "== $task: recording $train_eps training episodes through the camera path"
  echo "   (simulated Panda in the train variation -> camera stream -> ingest -> store; then the labeler"
  echo "    asks the simulated VLM's OpenAI-compatible endpoint about each window's first frame and the"
  echo "    answer is copied to the window, paper App. A.2 — the path a lab's own VLM takes)"
  $ctree store init-task "${A[@]}" --task "$task"
  rec="panda-rec-$task"
  "$build"/bin/sim_controller --gateway "127.0.0.1:$((base + 5))" --ingest "127.0.0.1:$base" \
    --store "127.0.0.1:$((base + 3))" --vlm_listen "127.0.0.1:$((base + 7))" \
    --robot "$rec" --task "$task" --split train --seed 0 --fps 100 --idle_fps 0 \
    > "$data/logs/sim_controller_$rec.log" 2>&1 &
  sim_pid=$!
  wait_robot "$rec"
  for e in $(seq 1 "$train_eps"); do
    $ctree episode run "${A[@]}" --task "$task" --robot "$rec" --mode record --split train \
      --episode-id "$task-train-$e" > "$out/report/$task-train-$e.txt"
    tail -1 "$out/report/$task-train-$e.txt"
  done
  # Labels through the labeler service and HTTP, as a lab's come from its VLM (issue 11); the
  # endpoint asks the labeler to retry while a window's frames are still on their way.
  $ctree label "${A[@]}" --task "$task" --endpoint "http://127.0.0.1:$((base + 7))/v1" --model sim-vlm-v1 \
    --annotator sim-vlm --rate 50 | tee "$out/report/$task.labelling.txt"
  kill "$sim_pid" 2>/dev/null; wait "$sim_pid" 2>/dev/null || true; sim_pid=""

  enc=()
  if [[ -n $onnx ]]; then
    enc=(--encoder onnx --onnx-model "$onnx")
    [[ -n $pooling ]] && enc+=(--onnx-pooling "$pooling")
    [[ -n $input_size ]] && enc+=(--onnx-input-size "$input_size")
    echo "== $task: training over RPC (encoder: pretrained ONNX $onnx, pyramid-pooled last feature map)"
  else
    echo "== $task: training over RPC (encoder: the embedded classic encoder, no pretrained weights;"
    echo "   for the pretrained path pass --encoder-onnx MODEL.onnx, e.g. a ResNet-18 from scripts/export_resnet18.py)"
  fi
  $ctree train "${A[@]}" --task "$task" --steps "$steps" --seed 0 --activate "${enc[@]}" "${train_flags[@]}" \
    | tee "$out/report/$task.training.txt"

  echo "== $task: $eval_eps evaluation episodes closed-loop through the gateway (test variation)"
  $ctree export "${A[@]}" --task "$task" --format text > "$out/report/$task.tree.txt"
  $ctree export "${A[@]}" --task "$task" --format dot --out "$out/report/$task.tree.svg" \
    || $ctree export "${A[@]}" --task "$task" --format dot --out "$out/report/$task.tree.dot"
  robot="panda-sim-$task"
  "$build"/bin/sim_controller --gateway "127.0.0.1:$((base + 5))" --ingest "127.0.0.1:$base" --robot "$robot" \
    --task "$task" --split test --fps 100 --idle_fps 5 > "$data/logs/sim_controller_$task.log" 2>&1 &
  sim_pid=$!
  wait_robot "$robot"
  crs=()
  for e in $(seq 1 "$eval_eps"); do
    id="$task-eval-$e"
    $ctree episode run "${A[@]}" --task "$task" --robot "$robot" --mode evaluation --episode-id "$id" \
      | tee "$out/report/$id.txt"
    crs+=("$(grep -o 'completion rate: [0-9.]*' "$out/report/$id.txt" | awk '{print $3}')")
    $ctree audit "${A[@]}" --episode "$id" --paths > "$out/report/$id.decisions.txt"
    $ctree episode commands "${A[@]}" "$id" > "$out/report/$id.commands.txt"
  done
  kill "$sim_pid" 2>/dev/null; wait "$sim_pid" 2>/dev/null || true; sim_pid=""
  /usr/bin/python3 - "$task" "${crs[@]}" >> "$out/report/completion_rates.txt" <<'PY'
import statistics, sys
task, crs = sys.argv[1], [float(x) for x in sys.argv[2:]]
print(f"{task:<14} {'yes':<8} {statistics.mean(crs):<10.3f} {statistics.pstdev(crs):<10.3f} {len(crs)}")
PY

  echo "== $task: diagnosing and intervening on one wrong decision"
  wrong=$($ctree audit "${A[@]}" --mismatch --limit 50 | awk -v t="$task-eval" '$2 ~ t && !found {print $1; found = 1}')
  if [[ -n $wrong ]]; then
    $ctree diagnose "${A[@]}" "$wrong" | tee "$out/report/$task.diagnosis.txt"
    # Every edit of the suggestion (one, or more when no single concept reaches the correct path).
    read -r -a edits <<< "$(grep -m1 'suggested: ctree intervene' "$out/report/$task.diagnosis.txt" | grep -o -- '--set [^ ]*' | tr '\n' ' ')"
    $ctree intervene "${A[@]}" "$wrong" "${edits[@]}" --operator demo | tee "$out/report/$task.intervention.txt"
    # What the concept layer would have had to read for the expert's skill (fewest concepts),
    # kept with the decision.
    expected=$(head -1 "$out/report/$task.diagnosis.txt" | sed -n 's/.*expected //p')
    $ctree counterfactual "${A[@]}" "$wrong" --skill "$expected" --keep | tee "$out/report/$task.counterfactual.txt"
  else
    echo "no wrong decision in the evaluation episodes of $task" | tee "$out/report/$task.diagnosis.txt"
  fi
done

$ctree audit "${A[@]}" --limit 100000 > "$out/report/audit.txt"
$ctree audit "${A[@]}" --mismatch --limit 100000 > "$out/report/audit_mismatches.txt"
{
  echo "decisions: $(tail -1 "$out/report/audit.txt")"
  echo "mismatches: $(tail -1 "$out/report/audit_mismatches.txt")"
  $ctree models list "${A[@]}"
} > "$out/report/audit_summary.txt"
# A consistent copy of the store's database (SQLite's online backup API, the stack keeps running).
$ctree store backup "${A[@]}" --out "$out/report/store-backup.db"

echo
echo "== completion rate (ConceptTree with history, evaluation protocol: a wrong prediction is recorded, the expert skill executed)"
cat "$out/report/completion_rates.txt"
echo
echo "report: $out/report/ (trees, per-episode decision paths, diagnosis + intervention, audit summary)"

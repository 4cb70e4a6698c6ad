#!/usr/bin/env bash
# The library benchmarks beside their peers in one run, written to docs/BENCHMARKS.md
# (issue 12): tree fit / predict against scikit-learn on the same data (identity checked
# first), concept-layer training, the classic encoder, and ResNet-18's forward pass in OpenCV
# dnn against PyTorch eager on the same input and threads. Every figure is a ratio or a time
# measured in this run on this machine; rows the script cannot measure yet say so.
#
# Then the service path on a stack it starts on loopback (scripts/bench_services.sh): training
# over RPC, decisions through the whole path for one robot and for fleets at 10 Hz (`ctree bench
# decide`), the policy service alone, the store's frame rate; and a plot of p99 against robots.
#
#   scripts/bench.sh [--out docs/BENCHMARKS.md] [--threads 1] [--seconds 20] [--keep WORK]
#   scripts/bench.sh --report-only WORK     # rewrite the page from a kept run's files
#
# Not part of scripts/test.sh (no timed assertions in the suite). About 17 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/BENCHMARKS.md
threads=1
seconds=20
keep=""
report_only=""
while [[ $# -gt 0 ]]; do
  case $1 in
    --keep) keep=$2; shift 2 ;;
    --report-only) [[ -d ${2:-} ]] || { echo "bench.sh: --report-only needs a kept run's folder" >&2; exit 2; }
      report_only=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --seconds) [[ ${2:-} =~ ^[1-9][0-9]*$ ]] || { echo "bench.sh: --seconds needs a positive integer" >&2; exit 2; }
      seconds=$2; shift 2 ;;
    --threads) [[ ${2:-} =~ ^[1-9][0-9]*$ ]] || { echo "bench.sh: --threads needs a positive integer" >&2; exit 2; }
      threads=$2; shift 2 ;;
    -h|--help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
build=${CT_BUILD_DIR:-build}
py=/usr/bin/python3
export CCACHE_DIR=${CCACHE_DIR:-$PWD/.ccache}
measure() {
  [[ -f $build/CMakeCache.txt ]] || cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  cmake --build "$build" --target tree_bench concept_layer_bench perception_bench onnx_bench ctree store_service \
    concept_service policy_service ingest_service trainer_service gateway_service labeler_service sim_controller >/dev/null

  echo "== tree: data and scikit-learn's timing (bench/tree_bench_data.py)"
  $py bench/tree_bench_data.py --out "$work/tree" > "$work/sklearn.json"
  echo "== tree: ours on the same data (identity with sklearn checked first)"
  CT_TREE_BENCH_DATA="$work/tree" "$build/bin/tree_bench" --benchmark_format=json --benchmark_out="$work/tree.json" \
    --benchmark_out_format=json > "$work/tree.txt"
  grep -q "identical to sklearn: yes" "$work/tree.txt" || { cat "$work/tree.txt" >&2; echo "bench.sh: the tree differs from sklearn's" >&2; exit 1; }
  echo "== concept layer, classic encoder"
  "$build/bin/concept_layer_bench" --benchmark_out="$work/concept.json" --benchmark_out_format=json >/dev/null
  "$build/bin/perception_bench" --benchmark_filter=ClassicEncoder --benchmark_out="$work/perception.json" \
    --benchmark_out_format=json >/dev/null
  echo "== ResNet-18 forward: OpenCV dnn against PyTorch eager, $threads thread(s)"
  $py scripts/export_resnet18.py --random-init 0 --out "$work/resnet18.onnx" > "$work/export.txt" 2>&1 \
    || { cat "$work/export.txt" >&2; exit 1; }
  CT_BENCH_ONNX="$work/resnet18.onnx" CT_BENCH_THREADS=$threads "$build/bin/onnx_bench" \
    --benchmark_out="$work/onnx.json" --benchmark_out_format=json >/dev/null
  $py bench/torch_forward_timing.py --threads "$threads" --seconds 5 > "$work/torch.json"
  echo "== the service path (scripts/bench_services.sh)"
  CT_BUILD_DIR=$build scripts/bench_services.sh "$work/services" --seconds "$seconds"
  date -u +"%Y-%m-%d %H:%M UTC" > "$work/measured_at"
  echo "$seconds" > "$work/seconds"
  rm -rf "$work/services/stack" "$work/tree" "$work/resnet18.onnx" "$work/services/resnet18.onnx"
}
if [[ -n $report_only ]]; then
  work=$report_only
  seconds=$(cat "$work/seconds" 2>/dev/null || echo "$seconds")
else
  work=$(mktemp -d /tmp/ct-bench.XXXXXX)
  if [[ -n $keep ]]; then trap 'mkdir -p "$keep" && cp -r "$work"/. "$keep"/ && rm -rf "$work"' EXIT
  else trap 'rm -rf "$work"' EXIT; fi
  measure
fi

$py - "$work" "$out" "$threads" "$seconds" <<'PY'
import datetime, json, os, platform, subprocess, sys
work, out, threads, seconds = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
sys.path.insert(0, "scripts")
import bench_services_rows
class Results(dict):
    """Benchmarks by name; a lookup takes the name without Google Benchmark's "/min_time:..." suffixes."""
    def __getitem__(self, key):
        for name, b in self.items():
            if name == key or name.startswith(key + "/"):
                return b
        raise KeyError(key + " is not among " + ", ".join(self))
def bench(name):
    with open(os.path.join(work, name)) as f:
        return Results((b["name"], b) for b in json.load(f)["benchmarks"])
def ms(b):
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
    return b["real_time"] * scale
sk = json.load(open(os.path.join(work, "sklearn.json")))
tree = bench("tree.json")
concept = bench("concept.json")
perc = bench("perception.json")
onnx = bench("onnx.json")
torch = json.load(open(os.path.join(work, "torch.json")))
rows = sk["rows"]
fit = ms(tree["BM_TreeFit"]); sk_fit = sk["sklearn_fit_s_min"] * 1e3
pred_all = ms(tree["BM_TreePredictAll"]); sk_pred = sk["sklearn_predict_all_s_min"] * 1e3
one_ns = ms(tree["BM_TreePredictOne"]) * 1e6
path_ns = ms(tree["BM_TreeDecisionPathOne"]) * 1e6
paper = [b for n, b in concept.items() if n.startswith("BM_ConceptLayerTrain/2750/512/20/8/1000")][0]
big = [b for n, b in concept.items() if n.startswith("BM_ConceptLayerTrain/1750/17920")][0]
classic = ms(perc["BM_ClassicEncoder"])
cv = ms(onnx["BM_OnnxForward"]); th = torch["median_ms"]
def status(ok): return "met" if ok else "**missed**"
if "BM_TreeReadRows" in tree:
    read_ns = ms(tree["BM_TreeReadRows"]) * 1e6 / rows
    predict_note = (
        "* **Tree predict, batch.** The rows do not fit in the caches (%d x %d doubles, %.0f MB), and reading them\n"
        "  once, summing every value and nothing else (`BM_TreeReadRows`), takes %.1f ns per row in this run; each row's\n"
        "  looked-up values lie in its five cache lines, so the predict (%.1f ns, %.2f× that read) is near the\n"
        "  memory floor. 10× scikit-learn is %.1f ns per row, %.1f× below the time it takes to read the rows on this machine,\n"
        "  so no traversal meets it on this input (a batched, branch-free one is not built: it would save\n"
        "  instructions, not memory traffic).\n" % (rows, sk["features"], rows * sk["features"] * 8 / 1e6, read_ns,
                                                  pred_all * 1e6 / rows, pred_all * 1e6 / rows / read_ns,
                                                  sk_pred * 1e6 / rows / 10, read_ns / (sk_pred * 1e6 / rows / 10)))
else:
    predict_note = (
        "* **Tree predict, batch.** Rows are predicted one call at a time over the flat node array (a data-dependent\n"
        "  branch per level); a batched, branch-free traversal is not built.\n")
cpu = "unknown"
try:
    cpu = [l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")][0]
except Exception:
    pass
table = [
    ("tree fit, %d rows x %d, %d classes, depth 7 (identical tree)" % (rows, sk["features"], sk["classes"]),
     "≥ 10× faster than sklearn", "%.0f ms" % fit, "sklearn 1.2.1: %.0f ms" % sk_fit, "%.2f× faster" % (sk_fit / fit),
     status(sk_fit / fit >= 10)),
    ("tree predict, one row in-process", "≤ 100 ns", "%.0f ns" % one_ns,
     "sklearn predict one row: %.0f µs" % (sk["sklearn_predict_one_s"] * 1e6), "%.0f× faster" % (sk["sklearn_predict_one_s"] * 1e9 / one_ns),
     status(one_ns <= 100)),
    ("tree decision path of one row (nodes, thresholds, margins: what a decision stores)", "reported", "%.0f ns" % path_ns,
     "—", "—", "reported"),
    ("tree predict, batch of %d rows, per row" % rows, "≥ 10× sklearn", "%.1f ns" % (pred_all * 1e6 / rows),
     "sklearn: %.1f ns" % (sk_pred * 1e6 / rows), "%.2f× faster" % (sk_pred / pred_all), status(sk_pred / pred_all >= 10)),
    ("concept layer, 1000 Adam steps, batch 512, d = 512, M = 20 (N = 2750)", "≤ 2 s", "%.2f s" % (ms(paper) / 1e3),
     "—", "—", status(ms(paper) <= 2000)),
    ("concept layer, 100 steps at d = 17,920 (the pretrained pyramid), M = 11", "reported", "%.2f s (%.1f ms/step)" % (ms(big) / 1e3, big.get("ms_per_step", 0)),
     "—", "—", "reported"),
    ("classic encoder, one 256×256 frame", "≤ 2 ms", "%.2f ms" % classic, "—", "—", status(classic <= 2)),
    ("ResNet-18 forward, 1×3×224×224, %d thread(s): OpenCV 4.6 dnn vs PyTorch %s eager" % (threads, torch["torch_version"]),
     "≤ 1.0× torch's time", "%.1f ms" % cv, "torch: %.1f ms (median of %d)" % (th, torch["runs"]), "%.2f× torch's time" % (cv / th),
     status(cv / th <= 1.0)),
]
services = bench_services_rows.Rows(os.path.join(work, "services"), status)
table += services.table
services.write_plot(os.path.join(os.path.dirname(os.path.abspath(out)), "benchmarks", "p99_vs_robots.svg"))
measured = os.path.join(work, "measured_at")
now = open(measured).read().strip() if os.path.exists(measured) else \
    datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
with open(out, "w") as f:
    f.write("# Benchmarks\n\n")
    f.write("Generated by `scripts/bench.sh --threads %d` on %s: %s, %d cores, %s. Every ratio compares two\n"
            "programs run one after the other in this run on this machine (shared, so expect a few percent of noise).\n"
            "The tree's identity with scikit-learn's is checked before it is timed.\n\n" % (threads, now, cpu, os.cpu_count(), platform.platform()))
    f.write("| figure | goal (issue 12) | ours | peer | ratio | |\n|---|---|---|---|---|---|\n")
    for r in table:
        f.write("| " + " | ".join(r) + " |\n")
    f.write("\n## What stands in the way of the missed goals\n\n"
            "* **Tree fit.** About two thirds of the fit is the in-node sort that scikit-learn's exact tie order needs\n"
            "  (docs/TREE.md). Issue 12's design, a fast split search that falls back to the exact path only near a tie,\n"
            "  is not built, and on this data the fallback would run at every node: with balanced class weights\n"
            "  sklearn's `weighted_n_left` and every node's `weighted_n_node_samples` are floating-point sums of mixed\n"
            "  class weights in the order its introsort leaves the samples, each feature's sort starting from the order\n"
            "  the previous feature's sort left, so the node arrays' last bits (compared bit for bit by the parity tests)\n"
            "  depend on how every sort ordered its ties; and in the history-expanded rows each column holds 1,798 to\n"
            "  2,000 distinct float32 values over 100,000 rows (every value 50 times: previous window x current window),\n"
            "  so every sort has ties. A faster identical fit needs a faster implementation of the same introsort, or\n"
            "  both cores across sibling nodes; neither is built.\n"
            + predict_note +
            "* **ResNet-18 in OpenCV dnn.** OpenCV 4.6's CPU convolutions against PyTorch 1.13's on one\n"
            "  thread; the pretrained path's encode cost is dominated by it.\n")
    f.write(services.notes)
    f.write(services.sections(seconds))
    f.write("\n## Commands\n\n```\n/usr/bin/python3 bench/tree_bench_data.py --out DIR          # data, sklearn's timing and tree\n"
            "CT_TREE_BENCH_DATA=DIR build/bin/tree_bench               # ours; checks identity first\n"
            "build/bin/concept_layer_bench\nbuild/bin/perception_bench --benchmark_filter=ClassicEncoder\n"
            "/usr/bin/python3 scripts/export_resnet18.py --random-init 0 --out R.onnx\n"
            "CT_BENCH_ONNX=R.onnx CT_BENCH_THREADS=%d build/bin/onnx_bench\n"
            "/usr/bin/python3 bench/torch_forward_timing.py --threads %d\n"
            "scripts/bench_services.sh WORK --seconds %d               # the service rows (ctree bench decide)\n```\n\n"
            "This run's files are in `docs/benchmarks/run/` (`scripts/bench.sh --keep DIR` keeps them);\n"
            "`scripts/bench.sh --report-only docs/benchmarks/run` rewrites this page from them.\n"
            % (threads, threads, seconds))
print(open(out).read())
PY

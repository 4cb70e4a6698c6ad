#!/usr/bin/env bash
# The README's main command, scripts/demo.sh --quick, end to end on the built binaries:
# exit 0, the report folder's files with sane contents, and no process left behind.
# usage: demo_quick_test.sh SOURCE_DIR BINARY_DIR PYTHON [ONNX_MODEL MIN_CR]
#   With ONNX_MODEL: the pretrained-encoder path (--encoder-onnx). MIN_CR > 0: the completion
#   rate must reach it and the concept values on the decision paths must sit near 0 and 1
#   (mean |c - 0.5| >= 0.3); both are printed in any case.
set -euo pipefail
src="$1"; bin="$2"; python="$3"; onnx="${4:-}"; min_cr="${5:-0}"
extra=()
[[ -n $onnx ]] && extra=(--encoder-onnx "$onnx")
tmp="$(mktemp -d /tmp/ct_demo_test_XXXXXX)"
trap 'rm -rf "$tmp"' EXIT
# Ten consecutive free loopback ports: the services, the simulated VLM (+7) and the console (+9).
base=$("$python" - <<'PY'
import random, socket
for _ in range(200):
    b = random.randrange(20000, 32000)  # below the kernel's ephemeral range (32768-60999)
    socks = []
    try:
        for p in range(b, b + 10):
            s = socket.socket(); s.bind(("127.0.0.1", p)); socks.append(s)
        print(b); break
    except OSError:
        pass
    finally:
        for s in socks: s.close()
PY
)
start=$(date +%s)
if ! CT_DEMO_NO_BUILD=1 CT_DEMO_BUILD_DIR="$bin" CT_DEMO_BASE_PORT="$base" \
    "$src/scripts/demo.sh" --quick "${extra[@]}" --out "$tmp/demo" > "$tmp/log" 2>&1; then
  tail -60 "$tmp/log"
  echo "demo.sh --quick failed"
  exit 1
fi
echo "demo.sh --quick: $(( $(date +%s) - start )) s (ports $base..$((base + 9)))"
grep -q "operator console: open http://127.0.0.1:$((base + 9))/" "$tmp/log" || { echo "no console URL in the demo's output"; exit 1; }
grep -q '"event":"listening"' "$tmp/demo/var/logs/console.log" || { echo "the console did not listen"; cat "$tmp/demo/var/logs/console.log"; exit 1; }
r="$tmp/demo/report"
for f in completion_rates.txt heat-bread.tree.txt heat-bread-eval-1.txt heat-bread-eval-1.decisions.txt \
         heat-bread-eval-1.commands.txt heat-bread-train-1.txt heat-bread.training.txt heat-bread.diagnosis.txt \
         audit_summary.txt; do
  [[ -s "$r/$f" ]] || { echo "missing or empty: $f"; ls -la "$r"; exit 1; }
done
"$python" - "$r" "$min_cr" <<'PY'
import os, re, sys
r, min_cr = sys.argv[1], float(sys.argv[2])
rows = [l.split() for l in open(os.path.join(r, "completion_rates.txt")).read().splitlines()[1:]]
assert len(rows) == 1 and rows[0][0] == "heat-bread", rows
cr = float(rows[0][2])
assert min_cr <= cr <= 1.0, f"completion rate {cr} below {min_cr}"
assert int(rows[0][4]) == 2, rows
eval1 = open(os.path.join(r, "heat-bread-eval-1.txt")).read()
assert "SUCCEEDED" in eval1 and "completion rate:" in eval1, eval1
cmds = open(os.path.join(r, "heat-bread-eval-1.commands.txt")).read()
import re
m = re.search(r"(\d+) command\(s\)", cmds)
assert m and 1 <= int(m.group(1)) <= 7, cmds
dec = open(os.path.join(r, "heat-bread-eval-1.decisions.txt")).read()
assert "<=" in dec or ">" in dec, dec[:500]
if True:
    # Every decision path's concept values: "node N  name = value <= thr -> branch".
    values = []
    for e in range(1, 3):
        text = open(os.path.join(r, f"heat-bread-eval-{e}.decisions.txt")).read()
        values += [float(v) for v in re.findall(r"=\s*([0-9.]+)\s*(?:<=|>)", text)]
    assert values, dec[:500]
    margin = sum(abs(v - 0.5) for v in values) / len(values)
    print(f"decision paths: {len(values)} concept values, mean |c - 0.5| = {margin:.3f}")
    if min_cr > 0:
        assert margin >= 0.3, f"concept values on the decision paths sit near 0.5 (mean |c - 0.5| = {margin:.3f})"
# The diagnosed wrong decision: its suggested edit, applied as an intervention, gives the
# expected skill (issue 14: an edit that really fixes the decision).
diag = open(os.path.join(r, "heat-bread.diagnosis.txt")).read()
if "no wrong decision" not in diag:
    expected = re.search(r"expected (\S.*)$", diag.splitlines()[0]).group(1)
    assert "the correct path allows" in diag and "suggested: ctree intervene" in diag, diag
    after = re.search(r"skill after that edit: (.*)", diag).group(1).strip()
    assert after == expected, (after, expected, diag)
    iv = open(os.path.join(r, "heat-bread.intervention.txt")).read()
    new = re.search(r"new skill (.*)", iv).group(1).strip()
    assert new == expected, (new, expected, iv)
    print(f"diagnosis: the suggested edit turns the decision into {expected}")
    cf = open(os.path.join(r, "heat-bread.counterfactual.txt")).read()
    assert f"for {expected} the concept layer would have to read" in cf and "stored as counterfactual" in cf, cf
    print(f"counterfactual: {cf.splitlines()[0]}")
train = open(os.path.join(r, "heat-bread.training.txt")).read()
assert "registered" in train, train[-500:]
summary = open(os.path.join(r, "audit_summary.txt")).read()
assert "decisions:" in summary and "heat-bread-1" in summary, summary
import sqlite3
backup = sqlite3.connect(os.path.join(r, "store-backup.db"))
assert backup.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
decisions = backup.execute("SELECT count(*) FROM decisions").fetchone()[0]
pending = backup.execute("SELECT count(*) FROM commands WHERE state = 8").fetchone()[0]
assert decisions > 0 and pending == 0, (decisions, pending)
if "no wrong decision" not in diag:
    assert backup.execute("SELECT count(*) FROM counterfactuals").fetchone()[0] == 1
# The training labels came through the labeler service and HTTP from the simulated VLM's
# endpoint: one valid answer per recorded window, stored with its reply and cost.
answers = backup.execute("SELECT count(*), sum(ok) FROM label_answers WHERE annotator = 'sim-vlm'").fetchone()
windows = backup.execute("SELECT count(*) FROM frames f JOIN episodes e ON e.episode_id = f.episode_id "
                         "WHERE e.split = 'train' AND f.window_index = 0").fetchone()[0]
assert answers[0] == windows and answers[1] == windows and windows > 0, (answers, windows)
vlm_labels = backup.execute("SELECT count(*) FROM labels WHERE annotator = 'sim-vlm' AND model = 'sim-vlm-v1' "
                            "AND prompt_version = 'ct-label-v1'").fetchone()[0]
assert vlm_labels > 0, vlm_labels
labelling = open(os.path.join(r, "heat-bread.labelling.txt")).read()
assert "succeeded" in labelling and "cost:" in labelling, labelling
print(f"labels: {windows} windows answered over HTTP by the simulated VLM, {vlm_labels} frame labels")
print(f"store backup: integrity ok, {decisions} decisions, no command left PENDING")
print("report ok: CR", cr)
PY
grep -q '"event":"window_answer_ready"' "$tmp/demo/var/logs/sim_controller_panda-rec-heat-bread.log" \
  || { echo "the recording controller's simulated VLM saw no window"; exit 1; }
# Nothing the demo started is still running.
if pgrep -f -- "$tmp/demo" > /dev/null; then
  echo "processes left behind:"; pgrep -af -- "$tmp/demo"; exit 1
fi
echo "ok"

#!/usr/bin/env bash
# ctree experiment --quick end to end: structure and sanity of results.json and the other
# outputs (CR in [0, 1], every method with and without history, no NaN) -- not a winner.
# usage: experiment_cli_test.sh CTREE PYTHON [extra ctree flags...]
set -euo pipefail
ctree="$1"; python="$2"; shift 2
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
start=$(date +%s)
# Bad --test-seed-base values are one-line errors.
for bad in -1 abc; do
  if err=$("$ctree" experiment --quick --no-progress --test-seed-base "$bad" --out "$out/bad" 2>&1); then
    echo "--test-seed-base $bad was accepted"; exit 1
  fi
  [[ $(printf '%s\n' "$err" | wc -l) -eq 1 && $err == *test-seed-base* ]] || { echo "unclear error: $err"; exit 1; }
done
if err=$("$ctree" experiment --quick --no-progress --decision-concepts sometimes --out "$out/bad" 2>&1); then
  echo "--decision-concepts sometimes was accepted"; exit 1
fi
[[ $(printf '%s\n' "$err" | wc -l) -eq 1 && $err == *"is not choose, held-out or in-sample"* ]] || { echo "unclear error: $err"; exit 1; }
"$ctree" experiment --quick --no-progress --test-seed-base 7 --feature-cache "$out/cache" --out "$out" "$@"
ls "$out"/cache/*.ctfc > /dev/null || { echo "no feature cache file written"; exit 1; }
echo "ctree experiment --quick $*: $(( $(date +%s) - start )) s"
"$python" - "$out" <<'PY'
import json, math, os, sys
out = sys.argv[1]
with open(os.path.join(out, "results.json")) as f:
    text = f.read()
assert "NaN" not in text and "Infinity" not in text, "non-finite number in results.json"
j = json.loads(text)
rows = j["rows"]
methods = {"ConceptTree", "ConceptSLC", "VLG-CBM-style", "Label-free-CBM-style"}
seen = set()
for r in rows:
    for k in ("task", "method", "history", "cr_mean", "cr_std", "seeds", "step_accuracy"):
        assert k in r, f"row lacks {k}: {r}"
    assert isinstance(r["cr_mean"], (int, float)) and 0.0 <= r["cr_mean"] <= 1.0, r
    assert isinstance(r["cr_std"], (int, float)) and 0.0 <= r["cr_std"] <= 0.5, r
    assert 0.0 <= r["step_accuracy"] <= 1.0, r
    assert r["seeds"] == j["experiment"]["seeds"], r
    assert all(0.0 <= x <= 1.0 for x in r["cr_per_seed"]), r
    seen.add((r["method"], r["history"]))
    if r["method"] == "ConceptTree" and j["experiment"]["decision_concepts"] != "in-sample":
        assert len(r["tree_on_held_out_concepts_per_seed"]) == r["seeds"], r  # its tree's reading per seed
        assert all(x in (0.0, 1.0) for x in r["tree_on_held_out_concepts_per_seed"]), r
missing = {(m, h) for m in methods for h in (False, True)} - seen
assert not missing, f"missing rows: {missing}"
assert j["experiment"]["seeds"] == 2 and j["experiment"]["quick"] is True
assert j["experiment"]["decision_concepts"] in ("in-sample", "held-out", "choose"), j["experiment"]
ab = j["ablations"]
assert {s["setting"] for s in ab["settings"]} == {"full", "w/o history", "w/o skill loss", "w/ similarity target",
                                                 "w/ standardised inputs + weight decay",
                                                 "tree on in-sample concepts"}
assert j["experiment"]["test_sim_seeds_from"] == 7, j["experiment"]
t0 = j["tasks"][0]
assert 0.0 <= t0["window_drift"] <= 0.2 and 0.0 <= t0["vlm_label_error"] <= 0.2, t0
assert t0["feature_cache"]["misses"] > 0, t0
assert sorted({d["depth"] for d in ab["depth"]}) == list(range(1, 11))
assert sorted({l["lambda"] for l in ab["lambda"]}) == [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]
assert sorted({l["depth"] for l in ab["lambda"]}) == list(range(4, 11))
assert len(ab["lambda_best_depth"]) == 6
for x in ab["depth"] + ab["settings"]:
    assert 0.0 <= x["cr"]["mean"] <= 1.0, x
it = j["interpretability"]
assert len(it["tree_vs_linear"]) == 2
for x in it["tree_vs_linear"]:
    for part in ("tree", "linear"):
        for v in x[part].values():
            assert v is not None and math.isfinite(v["mean"]) and v["mean"] >= 0, x
imp = it["concept_importance"]
assert len(imp) == 2 and all(len(x["concepts"]) == 11 for x in imp)
iv = j["interventions"]
for x in iv["per_task"]:
    assert 0 <= x["fixed"] <= x["diagnosed"] <= x["errors"], x
assert iv["total"]["errors"] == len(iv["cases"])
oracle = j["diagnostics"]["oracle_perception"]
assert len(oracle) == 2 and all(0.0 <= x["cr_mean"] <= 1.0 for x in oracle), oracle
for f in ("report.md", "depth_ablation.png", "tree_complexity.png", "concept_importance_heat-bread.png",
          "tree_heat-bread.dot"):
    p = os.path.join(out, f)
    assert os.path.getsize(p) > 0, f
    if f.endswith(".png"):
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n", f
md = open(os.path.join(out, "report.md")).read()
for s in ("Completion rate (Table 1 analogue)", "Skill-loss weight", "Tree vs. sparse linear", "Intervention study"):
    assert s in md, s
print("results.json: %d rows, %d intervention cases; report and plots present" % (len(rows), len(iv["cases"])))
PY

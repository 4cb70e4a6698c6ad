#!/usr/bin/env bash
# The main job, end to end on the embedded default (the simulated kitchen).
#
# Until the simulator, the services and the robot gateway land, this runs the offline
# part that exists: set-up, build, then the sklearn-identical tree on a generated
# history-expanded concept dataset: fit, a decision path, a diagnosis + intervention,
# and the tree rendered to SVG, written to a report folder.
#
# When the gateway lands it will: start the stack and the simulated Panda controller,
# record training episodes through the camera path, label them with the simulated VLM,
# train over RPC, activate the model, run evaluation episodes closed-loop and print the
# completion-rate table (see README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/demo}
scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build --target ctree
mkdir -p "$out"
/usr/bin/python3 tests/tree/sklearn_reference.py --out "$out/data" >/dev/null
ctree=build/bin/ctree
$ctree tree fit --data "$out/data/case_7.csv" --label label --history --out "$out/model.pb"
$ctree tree export --model "$out/model.pb" --format text | tee "$out/tree.txt"
$ctree tree export --model "$out/model.pb" --format dot --out "$out/tree.svg" || echo "(graphviz missing: no SVG)"
$ctree tree explain --model "$out/model.pb" --data "$out/data/case_7_test.csv" --row 0 | tee "$out/explain.txt"
$ctree tree diagnose --model "$out/model.pb" --data "$out/data/case_7_test.csv" --row 0 --expected skill_03 \
  | tee "$out/diagnose.txt" || true
echo "report written to $out/"

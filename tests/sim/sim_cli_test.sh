#!/usr/bin/env bash
# ctree sim tasks | show | record, end to end: output files, exit codes, error messages.
set -euo pipefail
ctree="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$ctree" sim tasks | grep -q "heat-bread (Heat-Bread): 7 steps, 11 concepts" || fail "sim tasks"
"$ctree" sim tasks --json | /usr/bin/python3 -c 'import json,sys; t=json.load(sys.stdin); assert [x["id"] for x in t]==["fruits-snacks","heat-bread","cola","coffee"]; assert len(t[3]["concepts"])==21' \
  || fail "sim tasks --json"
for c in tasks record show; do "$ctree" sim "$c" --help | grep -q "usage: ctree sim $c" || fail "--help of $c"; done

"$ctree" sim show --task heat-bread --step 5 --split test --seed 2 --out "$tmp/hb5.png" >"$tmp/show.txt"
grep -q "display=end" "$tmp/show.txt" || fail "show prints the state"
grep -Eq "bread_inside_microwave +1" "$tmp/show.txt" || fail "show prints the truth"
/usr/bin/python3 - "$tmp/hb5.png" <<'PY' || fail "show writes a 1280x720 PNG"
import struct, sys
d = open(sys.argv[1], "rb").read(24)
assert d[:8] == b"\x89PNG\r\n\x1a\n"
assert struct.unpack(">II", d[16:24]) == (1280, 720)
PY
"$ctree" sim show --task coffee --step 9 --frame 30 --crop --out "$tmp/c9.png" | grep -q "frame 30 (in the window) of step 9" || fail "show --frame"

"$ctree" sim record --task heat-bread --episodes 1 --split train --seed 4 --out "$tmp/rec" | grep -q "goal reached" || fail "record"
ep="$tmp/rec/heat-bread-train-0004"
[ -f "$ep/episode.json" ] || fail "record writes episode.json"
[ "$(ls "$ep/frames" | wc -l)" -eq 350 ] || fail "record writes 350 frames"
/usr/bin/python3 - "$ep/episode.json" <<'PY' || fail "episode.json content"
import json, sys
j = json.load(open(sys.argv[1]))
assert j["task"] == "heat-bread" and j["split"] == "train" and j["seed"] == 4
assert j["annotator"]["simulated"] is True and j["similarity_annotator"]["simulated"] is True
assert len(j["skills"]) == 7 and len(j["frames"]) == 350
assert all(f["labels"] == j["frames"][50 * (f["index"] // 50)]["labels"] for f in j["frames"])
PY

set +e
"$ctree" sim show --task toast --out "$tmp/x.png" 2>"$tmp/err"; rc=$?
set -e
[ "$rc" -ne 0 ] || fail "unknown task must fail"
grep -q "unknown task 'toast'" "$tmp/err" || fail "unknown task message"
set +e
"$ctree" sim record --task cola --episodes 1 --split val --out "$tmp/y" 2>"$tmp/err"; rc=$?
set -e
[ "$rc" -ne 0 ] && grep -q "unknown split 'val'" "$tmp/err" || fail "bad split"
echo "sim CLI ok"

#!/usr/bin/env bash
# End-to-end checks of the offline `ctree tree` commands against scikit-learn's output
# (the sklearn_tree fixture's cases) and of its error messages and exit codes.
set -u
CTREE=$1
CASES=$2
PY=${CT_PYTHON:-/usr/bin/python3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail=0
check() { if eval "$2"; then echo "ok   - $1"; else echo "FAIL - $1"; fail=1; fi; }

# Fit through the CLI with each case's parameters; predictions and JSON must equal sklearn's.
for i in 0 3 5 7 12 19 26; do
  read -r crit cw depth seed < <("$PY" -c "
import json; p=json.load(open('$CASES/case_$i.json'))['params']
print(p['criterion'], p['class_weight'] or 'none', p['max_depth'] or 0, p['random_state'])")
  "$CTREE" tree fit --data "$CASES/case_$i.csv" --label label --criterion "$crit" --class-weight "$cw" \
      --max-depth "$depth" --seed "$seed" --out "$work/m$i.pb" 2>/dev/null
  check "case $i: fit exits 0" "[ -s '$work/m$i.pb' ]"
  "$CTREE" tree predict --model "$work/m$i.pb" --data "$CASES/case_${i}_test.csv" > "$work/p$i.txt"
  check "case $i: predictions equal sklearn's" "\"$PY\" -c \"
import json,sys; ref=json.load(open('$CASES/case_$i.json'))['predict']
got=open('$work/p$i.txt').read().split('\n')[:-1]
sys.exit(0 if got==ref else 1)\""
  "$CTREE" tree export --model "$work/m$i.pb" --format json > "$work/t$i.json"
  check "case $i: JSON nodes equal sklearn's arrays" "\"$PY\" -c \"
import json,sys; ref=json.load(open('$CASES/case_$i.json')); t=json.load(open('$work/t$i.json'))
n=t['nodes']
ok=[x['left'] for x in n]==ref['children_left'] and [x['right'] for x in n]==ref['children_right']
ok=ok and [x['feature'] if x['feature']>=0 else -2 for x in n]==ref['feature']
ok=ok and [x['threshold'] for x in n]==[float.fromhex(v) for v in ref['threshold']]
ok=ok and t['classes']==ref['classes']
sys.exit(0 if ok else 1)\""
  "$CTREE" tree export --model "$work/m$i.pb" --format text > "$work/x$i.txt"
  check "case $i: export text equals sklearn's export_text" "\"$PY\" -c \"
import json,sys; ref=json.load(open('$CASES/case_$i.json'))['export_text']
sys.exit(0 if open('$work/x$i.txt').read()==ref else 1)\""
done

# Label column present in the predict input is ignored; labels with commas survive quoting.
"$CTREE" tree predict --model "$work/m7.pb" --data "$CASES/case_7.csv" > "$work/p7b.txt"
check "label column ignored by predict" "[ \$(wc -l < '$work/p7b.txt') -eq \$(( \$(wc -l < '$CASES/case_7.csv') - 1 )) ]"
"$CTREE" tree explain --model "$work/m0.pb" --data "$CASES/case_0_test.csv" --row 2 > "$work/e.txt"
check "explain prints a path" "grep -q 'leaf' '$work/e.txt' && grep -q 'node   0' '$work/e.txt'"
# Diagnose row 0 against a skill the tree does not predict there (a divergent node), and
# against the one it does (a refusal that says so, exit non-zero).
pred0=$(head -n 1 "$work/p0.txt")
for s in "open(fridge)" "close(fridge)" "move(mango, fridge)"; do [ "$s" != "$pred0" ] && other=$s && break; done
"$CTREE" tree diagnose --model "$work/m0.pb" --data "$CASES/case_0_test.csv" --row 0 --expected "$other" --json > "$work/d.json"
check "diagnose finds where a wrong prediction diverges (exit 0, JSON)" "[ $? -eq 0 ] && \"$PY\" -c \"
import json,sys; d=json.load(open('$work/d.json')); sys.exit(0 if d['divergent_node'] >= 0 else 1)\""
check "diagnose's edits reach the expected skill, the divergent concept first" "\"$PY\" -c \"
import json,sys; d=json.load(open('$work/d.json')); e=d['edits']
ok = d['after_edit']['skill'] == '$other' and e and e[0]['feature'] == d['feature'] and d['single_edit'] == (len(e) == 1)
sys.exit(0 if ok else 1)\""
"$CTREE" tree diagnose --model "$work/m0.pb" --data "$CASES/case_0_test.csv" --row 0 --expected "$pred0" > "$work/d2.txt" 2>&1
check "diagnose refuses when the tree already predicts the skill" "[ $? -ne 0 ] && grep -q 'already predicts' '$work/d2.txt'"

# Errors name file, line and column, and exit non-zero.
printf 'a,b,skill\n1,2,x\n3,nan,y\n' > "$work/nan.csv"
printf 'a,b,skill\n1,2,x\n3,y\n' > "$work/ragged.csv"
printf 'a,b,skill\n1,2,x\n"3,4,y\n' > "$work/quote.csv"
printf 'a,b,skill\n1,zz,x\n' > "$work/text.csv"
err() { "$CTREE" "$@" --out "$work/e.pb" 2>&1 >/dev/null; echo "rc=$?"; }
check "NaN is rejected with file:line:column" "err tree fit --data '$work/nan.csv' | grep -q \"nan.csv:3: column 'b': value is NaN\""
check "ragged row is rejected with its line" "err tree fit --data '$work/ragged.csv' | grep -q 'ragged.csv:3: row has 2 fields'"
check "unterminated quote is rejected" "err tree fit --data '$work/quote.csv' | grep -q 'unterminated quoted field'"
check "non-number is rejected" "err tree fit --data '$work/text.csv' | grep -q \"column 'b': 'zz' is not a number\""
check "unknown label column is named" "err tree fit --data '$work/nan.csv' --label nope | grep -q \"unknown column 'nope'\""
check "missing file is named" "err tree fit --data '$work/none.csv' | grep -q \"cannot open '$work/none.csv'\""
check "errors exit non-zero" "err tree fit --data '$work/nan.csv' | grep -q 'rc=1'"
check "unknown flag is an error" "err tree fit --data '$work/nan.csv' --frobnicate 1 | grep -q 'unknown flag --frobnicate'"
head -c 100 "$work/m0.pb" > "$work/trunc.pb"
check "truncated model is rejected" "\"$CTREE\" tree predict --model '$work/trunc.pb' --data '$CASES/case_0_test.csv' 2>&1 | grep -q 'truncated'"
check "predict with a missing column names it" "\"$CTREE\" tree predict --model '$work/m0.pb' --data '$work/nan.csv' 2>&1 | grep -q 'unknown column'"
for c in fit predict export explain intervene diagnose; do
  check "--help for tree $c" "\"$CTREE\" tree $c --help | grep -q usage:"
done
check "ctree --help lists groups" "\"$CTREE\" --help | grep -q 'tree'"
exit $fail

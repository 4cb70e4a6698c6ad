#!/usr/bin/env bash
# Regenerates the sample frames in docs/sim/ with `ctree sim show` (see docs/SIMULATOR.md).
#   docs/sim/make_samples.sh [path/to/ctree]
# 256x256 files are the model's input (centre crop resized, sensor noise included);
# the *_full.png files are the raw 1280x720 side-camera frame without sensor noise
# (--clean) to keep them small. frameNN: frame NN of the step's skill (0..49 is its window,
# 45 shows the arm at the object near the window's end, 70..75 the effect after the window).
set -euo pipefail
ctree=${1:-build/bin/ctree}
out=$(cd "$(dirname "$0")" && pwd)
show() {  # task split seed step frame name
  local extra=()
  [ "$5" != 0 ] && extra=(--frame "$5")
  "$ctree" sim show --task "$1" --split "$2" --seed "$3" --step "$4" "${extra[@]}" --crop --out "$out/$6.png" >/dev/null
}
full() {  # task split seed step frame name
  local extra=()
  [ "$5" != 0 ] && extra=(--frame "$5")
  "$ctree" sim show --task "$1" --split "$2" --seed "$3" --step "$4" "${extra[@]}" --clean --out "$out/$6.png" >/dev/null
}
# Fruits-Snacks: start, three fruits in the open fridge, a box going into the cabinet; test variation.
show fruits-snacks train 0 1 0  fruits-snacks_train_step1
show fruits-snacks train 0 5 0  fruits-snacks_train_step5
show fruits-snacks train 0 8 45 fruits-snacks_train_step8_frame45
show fruits-snacks train 0 8 70 fruits-snacks_train_step8_frame70
show fruits-snacks test  1 1 0  fruits-snacks_test_step1
show fruits-snacks test  1 7 0  fruits-snacks_test_step7
full fruits-snacks train 0 3 70 fruits-snacks_train_step3_frame70_full
# Heat-Bread: the aliased pairs (3/6 identical, 4/5 differ only in the display).
show heat-bread train 0 3 0  heat-bread_train_step3
show heat-bread train 0 6 0  heat-bread_train_step6
show heat-bread train 0 4 0  heat-bread_train_step4
show heat-bread train 0 5 0  heat-bread_train_step5
show heat-bread test  1 2 45 heat-bread_test_step2_frame45
full heat-bread train 0 4 70 heat-bread_train_step4_frame70_full
# Cola: cup in the closed fridge, open fridge, cola + straw, can in the bin; test variation.
show cola train 0 1 0  cola_train_step1
show cola train 0 2 0  cola_train_step2
show cola train 0 6 0  cola_train_step6
show cola train 0 7 0  cola_train_step7
show cola test  1 4 45 cola_test_step4_frame45
show cola test  1 4 75 cola_test_step4_frame75
full cola train 0 4 75 cola_train_step4_frame75_full
# Coffee: preheat pour (tilted, pouring), powder in the funnel, thin dark layer, coffee.
show coffee train 0 2 45 coffee_train_step2_frame45
show coffee train 0 2 75 coffee_train_step2_frame75
show coffee train 0 7 0  coffee_train_step7
show coffee train 0 9 0  coffee_train_step9
show coffee train 0 11 0 coffee_train_step11
show coffee test  1 6 75 coffee_test_step6_frame75
full coffee train 0 9 75 coffee_train_step9_frame75_full
du -ch "$out"/*.png | tail -1

#!/bin/sh
# The committed runs; from the repository root, shipped weights, seed 0 (third session).
set -e
R=results/release
# ReLeaSE's method (the defaults), both algos side by side, then the experimental-label predictor
sreinforce chem train --algo release --out $R/release > $R/release.log 2>&1 &
sreinforce chem train --algo s-release --out $R/s-release --compare $R/release > $R/s-release.log 2>&1 &
sreinforce chem train --algo release --predictor experimental --out $R/release-experimental > $R/release-experimental.log 2>&1 &
wait
# the recipe that meets the goals (docs/chem.md, "Meeting the goals"): both algos side by side
T="--baseline mean --max-tries 1 --gamma 1 --kl-coef 0.6 --repeat-limit 2 --lr 2e-3 --anneal-lr"
sreinforce chem train --algo release $T --out $R/tuned-release > $R/tuned-release.log 2>&1 &
sreinforce chem train --algo s-release $T --out $R/tuned-s-release --compare $R/tuned-release > $R/tuned-s-release.log 2>&1 &
wait
sreinforce chem train --algo release --predictor experimental $T --out $R/tuned-release-experimental > $R/tuned-release-experimental.log 2>&1

#!/bin/sh
# The committed runs; from the repository root, shipped weights, seed 0.
set -e
sreinforce chem train --algo release --out results/release/release > results/release/release.log 2>&1 &
sreinforce chem train --algo s-release --out results/release/s-release > results/release/s-release.log 2>&1 &
wait
sreinforce chem train --algo release --predictor experimental --out results/release/release-experimental > results/release/release-experimental.log 2>&1

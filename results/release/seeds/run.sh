#!/bin/sh
# Issue 16: 3 seeds x {release, s-release} x {defaults, recipe}, shipped weights, from the
# repository root. Two runs at a time (nice 10, one torch thread each); monitoring with 200
# molecules per iteration (it does not touch the training's random stream), 10,000 molecules
# per before/after evaluation.
R=results/release/seeds
T="--baseline mean --max-tries 1 --gamma 1 --kl-coef 0.6 --repeat-limit 2 --lr 2e-3 --anneal-lr"
M="--n-to-generate 200"
one() {  # name algo seed flags...
  name=$1; algo=$2; seed=$3; shift 3
  start=$(date +%s)
  nice -n 10 sreinforce chem train --algo $algo --seed $seed $M "$@" --out $R/$name > $R/$name.log 2>&1
  echo "$name $(( $(date +%s) - start ))" >> $R/wall.txt
}
for seed in 0 1 2; do
  one recipe-release-$seed release $seed $T &
  one recipe-s-release-$seed s-release $seed $T &
  wait
done
for seed in 0 1 2; do
  one defaults-release-$seed release $seed &
  one defaults-s-release-$seed s-release $seed &
  wait
done

#!/bin/sh
# Issue 16: 3 seeds x {release, s-release} x {defaults, recipe}, shipped weights, from the
# repository root, code of commit 39ea43f (copied aside, so later commits did not reach the
# runs). Monitoring with 200 molecules per iteration (its random stream is not the
# training's), 10,000 molecules per before/after evaluation; nice 10, one torch thread each,
# on the 2 shared cores. As run (report.md): `run.sh recipe 0`, ~10 min later `run.sh recipe 1 2`
# beside it, then `run.sh defaults 0 1 2`, stopped unfinished at the deadline (not committed),
# and the probe: the seed-0 ReLeaSE recipe with --scaffold-bucket 25 into probe-bucket25-release-0.
R=results/release/seeds
T="--baseline mean --max-tries 1 --gamma 1 --kl-coef 0.6 --repeat-limit 2 --lr 2e-3 --anneal-lr"
M="--n-to-generate 200"
one() {  # name algo seed flags...
  name=$1; algo=$2; seed=$3; shift 3
  start=$(date +%s)
  nice -n 10 sreinforce chem train --algo $algo --seed $seed $M "$@" --out $R/$name > $R/$name.log 2>&1
  echo "$name $(( $(date +%s) - start ))" >> $R/wall.txt
}
wave() {  # recipe|defaults seeds...
  kind=$1; shift
  for seed in "$@"; do
    if [ $kind = recipe ]; then F=$T; else F=; fi
    one $kind-release-$seed release $seed $F &
    one $kind-s-release-$seed s-release $seed $F &
  done
}
case "$1" in
  recipe) shift; wave recipe "$@"; wait ;;
  defaults) shift; wave defaults "$@"; wait ;;
  *) wave recipe 0 1 2; wait; wave defaults 0 1 2; wait ;;
esac

#!/bin/bash
# Issue 16: 3 seeds x {release, s-release} x {ReLeaSE's defaults, the recipe}, shipped weights,
# two runs at a time on 2 cores (one torch thread each), from the repository root with the
# package installed (make install). Monitoring with 200 molecules per iteration (its random
# stream is not the training's), 10,000 molecules per before/after evaluation. As run on
# 2026-12-15 at commit 9389eec (report.md): 2153 s for all 12 (started.txt, wall.txt).
O=results/release/seeds
T="--baseline mean --max-tries 1 --gamma 1 --kl-coef 0.6 --repeat-limit 2 --lr 2e-3 --anneal-lr"
one() {  # kind algo seed
  kind=$1; algo=$2; seed=$3; name=$kind-$algo-$seed
  if [ $kind = recipe ]; then F=$T; else F=; fi
  start=$(date +%s)
  sreinforce chem train --algo $algo --seed $seed --n-to-generate 200 $F --out $O/$name > $O/$name.log 2>&1
  echo "$name $(( $(date +%s) - start ))" >> $O/wall.txt
}
export -f one; export T O
start=$(date +%s)
for k in defaults recipe; do for s in 0 1 2; do for a in release s-release; do echo $k $a $s; done; done; done | xargs -P 2 -L 1 bash -c 'one "$0" "$1" "$2"'
echo "12 runs: $(( $(date +%s) - start )) s"

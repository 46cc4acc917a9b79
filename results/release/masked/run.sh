#!/bin/bash
# Issue 16 with the masked recipe: 3 seeds x {release, s-release} x {ReLeaSE's defaults, the
# masked recipe}, shipped weights, two runs at a time on 2 cores (one torch thread each), from
# the repository root with the package installed (make install). Monitoring with 200 molecules
# per iteration (its own random stream), 10,000 molecules per before/after evaluation,
# S-ReLeaSE with --final-fits 3. Longest runs first, so the two slots end together.
# RECIPE_EXTRA: flags added to the recipe's (empty for masked/ and masked-rerun/).
# The runs keep their before evaluations in $O/eval-cache (chem train --eval-cache): a seed's
# ReLeaSE run reads the one its S-ReLeaSE run made, and from the fifteenth session on also the
# fine-tuning's first 14 iterations, which the two share; the same files as computing them,
# clocks aside. The grids before masked-b100/ computed every one.
O=${O:-results/release/masked}
T="--baseline mean --max-tries 1 --gamma 1 --kl-coef 0.6 --repeat-limit 2 --lr 2e-3 --anneal-lr --grammar-mask --anchor-coef 0.5 --n-policy-replay 80 $RECIPE_EXTRA"
SR=${SR:-sreinforce}
one() {  # kind algo seed
  kind=$1; algo=$2; seed=$3; name=$kind-$algo-$seed
  if [ $kind = recipe ]; then F=$T; else F=; fi
  if [ $algo = s-release ]; then
    if [ $kind = recipe ]; then F="$F $FINAL_RECIPE"; else F="$F $FINAL_DEFAULTS"; fi
  fi
  start=$(date +%s)
  $SR chem train --algo $algo --seed $seed --n-to-generate 200 $F --eval-cache $O/eval-cache --out $O/$name > $O/$name.log 2>&1
  echo "$name $(( $(date +%s) - start ))" >> $O/wall.txt
}
# the S-ReLeaSE runs' final fits; the grids of masked/ and masked-rerun/ ran with the defaults
FINAL_RECIPE=${FINAL_RECIPE---final-fits 3}
FINAL_DEFAULTS=${FINAL_DEFAULTS---final-fits 3}
export -f one; export T O SR FINAL_RECIPE FINAL_DEFAULTS
start=$(date +%s)
echo "$(date) start${LD_PRELOAD:+ (LD_PRELOAD=$LD_PRELOAD)}" > $O/started.txt
for k in recipe defaults; do for a in s-release release; do for s in 0 1 2; do echo $k $a $s; done; done; done | xargs -P 2 -L 1 bash -c 'one "$0" "$1" "$2"'
echo "$(date) end: $(( $(date +%s) - start )) s for the 12 runs, 2 at a time" >> $O/started.txt

#!/bin/bash
# Issue 16, not shipped: 3 seeds x {release, s-release} x {ReLeaSE's defaults, the recipe} on the
# generator and Crippen predictor trained on randomised SMILES (`sreinforce chem pretrain
# --randomize`, results/release/probes.md). Those weights were the shipped ones at commit
# 3500854 only: check that commit out (git worktree add --detach DIR 3500854) and run this from
# its repository root with the package importable (PYTHONPATH=src). Two runs at a time on 2
# cores (one torch thread each). Monitoring with
# 200 molecules per iteration (its random stream is not the training's), 10,000 molecules per
# before/after evaluation; S-ReLeaSE runs end with --final-fits 3. The recipe's KL coefficient
# is 0.3 with these weights (0.6 with the earlier ones: results/release/probes.md).
# Timings of the committed runs: started.txt, wall.txt.
O=results/release/randomized-prior/seeds; mkdir -p $O
T="--baseline mean --max-tries 1 --gamma 1 --kl-coef 0.3 --repeat-limit 2 --lr 2e-3 --anneal-lr"
one() {  # kind algo seed
  kind=$1; algo=$2; seed=$3; name=$kind-$algo-$seed
  if [ $kind = recipe ]; then F=$T; else F=; fi
  if [ $algo = s-release ]; then F="$F --final-fits 3"; fi
  start=$(date +%s)
  sreinforce chem train --algo $algo --seed $seed --n-to-generate 200 $F --out $O/$name > $O/$name.log 2>&1
  echo "$name $(( $(date +%s) - start ))" >> $O/wall.txt
}
export -f one; export T O
start=$(date +%s)
echo "$(date) start" > $O/started.txt
for k in recipe defaults; do for s in 0 1 2; do for a in release s-release; do echo $k $a $s; done; done; done | xargs -P 2 -L 1 bash -c 'one "$0" "$1" "$2"'
echo "$(date) end: $(( $(date +%s) - start )) s for the 12 runs, 2 at a time" >> $O/started.txt

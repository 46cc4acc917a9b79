#!/bin/bash
# Issue 16: the recipe plus Blaschke et al. 2020's compound-similarity memory
# (--similarity-bucket 25, Tanimoto 0.6), 3 seeds x {release, s-release}, shipped weights, two
# runs at a time on 2 cores (one torch thread each), from the repository root with the package
# importable. As seeds/run.sh otherwise (200 monitoring molecules per iteration, 10,000 per
# evaluation); S-ReLeaSE runs end with --final-fits 3 (the same code as results/release/
# final_fits.py, which the seeds/ runs got afterwards). Timings: started.txt, wall.txt.
O=results/release/similarity; mkdir -p $O
T="--baseline mean --max-tries 1 --gamma 1 --kl-coef 0.6 --repeat-limit 2 --lr 2e-3 --anneal-lr --similarity-bucket 25"
export T O
start=$(date +%s)
echo "$(date) start" > $O/started.txt
# each line "ALGO SEED" is one run: $0 = algo, $1 = seed inside bash -c
for s in 0 1 2; do for a in release s-release; do echo $a $s; done; done | xargs -P 2 -L 1 bash -c '
  F="$T"; if [ "$0" = s-release ]; then F="$F --final-fits 3"; fi
  t0=$(date +%s)
  sreinforce chem train --algo "$0" --seed "$1" --n-to-generate 200 $F --out "$O/recipe-$0-$1" > "$O/recipe-$0-$1.log" 2>&1
  echo "recipe-$0-$1 $(( $(date +%s) - t0 ))" >> "$O/wall.txt"'
echo "$(date) end: $(( $(date +%s) - start )) s for the 6 runs, 2 at a time" >> $O/started.txt

#!/bin/bash
# The final grid of issue 16 (fourteenth session, 2026-12-21): masked-ro0/'s settings with
# --n-policy-replay 100 instead of the recipe's 80 (argparse keeps the later flag): the masked
# recipe with --reward-out 0, S-ReLeaSE's recipe runs with the final formulas of
# --final-fits 6 --final-fit-generations 50 --final-combine --final-combine-passes 2, the
# defaults' S-ReLeaSE runs without final fits. The script is ../masked/run.sh (which keeps the
# before evaluations in $O/eval-cache, not committed); from the repository root with the
# package installed (make install).
# From the seventeenth session it preloads tcmalloc where the library is there (Debian:
# apt-get install libtcmalloc-minimal4; TCMALLOC= runs on glibc's malloc, TCMALLOC=PATH names
# another): the same numbers, 2-11% less fine-tuning time on the 2-core AVX2 box (docs/chem.md).
TC=${TCMALLOC-/usr/lib/x86_64-linux-gnu/libtcmalloc_minimal.so.4}
if [ -n "$TC" ] && [ -e "$TC" ]; then export LD_PRELOAD="$TC${LD_PRELOAD:+:$LD_PRELOAD}"; fi
O=${O:-results/release/masked-b100} RECIPE_EXTRA="--reward-out 0 --n-policy-replay 100" \
FINAL_RECIPE="--final-fits 6 --final-fit-generations 50 --final-combine --final-combine-passes 2" FINAL_DEFAULTS="" \
exec bash "$(dirname "$0")/../masked/run.sh"

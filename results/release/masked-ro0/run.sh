#!/bin/bash
# The final grid of issue 16 (thirteenth session, 2026-12-20, the AVX-512 box): the masked
# recipe with --reward-out 0 (a valid molecule out of the logP window earns 0, as an invalid
# one does; ReLeaSE pays 1), S-ReLeaSE's recipe runs with the final formulas of
# --final-fits 6 --final-fit-generations 50 --final-combine --final-combine-passes 2, the
# defaults' S-ReLeaSE runs without final fits. The script is ../masked/run.sh; from the repository root with the
# package installed (make install).
O=${O:-results/release/masked-ro0} RECIPE_EXTRA="--reward-out 0" \
FINAL_RECIPE="--final-fits 6 --final-fit-generations 50 --final-combine --final-combine-passes 2" FINAL_DEFAULTS="" \
exec bash "$(dirname "$0")/../masked/run.sh"

#!/bin/bash
# The masked recipe's 12-run grid, rerun (twelfth session, 2026-12-20, the AVX-512 box): the
# same script as the first masked grid, ../masked/run.sh (it ran as a copy of it, byte for
# byte), writing here. From the repository root with the package installed (make install).
# S-ReLeaSE's recipe runs then had their final formulas refitted with the final settings:
#   for s in 0 1 2; do PYTHONPATH=src python results/release/final_fits.py 6 \
#       results/release/masked-rerun/recipe-s-release-$s --set final_combine=1; done
# (on the runs' generator_finetuned.pt, which is not committed).
O=${O:-results/release/masked-rerun} exec bash "$(dirname "$0")/../masked/run.sh"

"""Probe patch (not a flag): `sreinforce chem train` with every generator draw made under the
fixed grammar mask (`StackGRU.sample(grammar=True)`: fine-tuning batches, monitoring, the
anchor's prior draws and both 10,000-molecule evaluations). The loss is unchanged: it scores
the masked samples with the unmasked log-probabilities, so it raises the unmasked generator's
probability of what the masked sampler drew well. Usage, from the repository root:

    PYTHONPATH=src python results/release/grammar/masked_probe.py chem train ARGS...
"""
import sys

from sreinforce.chem import generator
from sreinforce.cli import main

_sample = generator.StackGRU.sample


def masked(self, n, generator=None, grammar=True):
    return _sample(self, n, generator, grammar=True)


generator.StackGRU.sample = masked

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

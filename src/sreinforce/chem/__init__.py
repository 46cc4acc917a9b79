"""ReLeaSE scenario: SMILES alphabet, stack-RNN generator, logP predictor, fingerprints, RL.

Needs the ``chem`` extra (RDKit). Modules that touch RDKit import it through ``_rdkit``.
"""

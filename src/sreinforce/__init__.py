"""sreinforce: S-REINFORCE, a neural policy distilled into readable formulas during training."""

__version__ = "0.1.0"

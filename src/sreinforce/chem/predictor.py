"""logP predictor as in ReLeaSE: embedding, one LSTM layer, two dense layers -> logP."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence

from sreinforce.chem import checkpoint
from sreinforce.chem.vocab import N_TOKENS, pad_batch


@dataclass
class PredictorConfig:
    """Sizes of the predictor."""

    embedding: int = 64
    """Token embedding size."""
    hidden: int = 128
    """LSTM hidden size."""
    dense: int = 128
    """Width of the first dense layer (the second maps to logP)."""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class LogPPredictor(nn.Module):
    """SMILES -> logP. Trained on standardised labels; ``predict`` returns logP units."""

    def __init__(self, config: PredictorConfig | None = None, mean: float = 0.0,
                 std: float = 1.0) -> None:
        super().__init__()
        self.config = c = config or PredictorConfig()
        self.embed = nn.Embedding(N_TOKENS, c.embedding)
        self.lstm = nn.LSTM(c.embedding, c.hidden, batch_first=True)
        self.dense = nn.Sequential(nn.Linear(c.hidden, c.dense), nn.ReLU(),
                                   nn.Linear(c.dense, 1))
        self.register_buffer("label_mean", torch.tensor(float(mean)))
        self.register_buffer("label_std", torch.tensor(float(std)))

    def normalised(self, smiles: list[str]) -> torch.Tensor:
        """Standardised prediction (B,) from the LSTM state after ``>``."""
        ids, mask = pad_batch(smiles)
        lengths = torch.from_numpy(mask.sum(1))
        packed = pack_padded_sequence(self.embed(torch.from_numpy(ids)), lengths,
                                      batch_first=True, enforce_sorted=False)
        _, (h, _) = self.lstm(packed)
        return self.dense(h[-1])[:, 0]

    @torch.no_grad()
    def predict(self, smiles: list[str], batch: int = 512) -> np.ndarray:
        """logP of each SMILES (float64); the SMILES need not be valid molecules."""
        was_training = self.training
        self.eval()
        out = [self.normalised(smiles[i:i + batch]) * self.label_std + self.label_mean
               for i in range(0, len(smiles), batch)]
        self.train(was_training)
        return torch.cat(out).double().numpy() if out else np.zeros(0)


def save(model: LogPPredictor, path, meta: dict | None = None) -> None:
    checkpoint.save(model, path, meta)


def load(path) -> tuple[LogPPredictor, dict]:
    return checkpoint.load(path, LogPPredictor, PredictorConfig)

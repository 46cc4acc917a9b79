"""Checkpoints as plain data: the config dict, the ``state_dict`` and a meta dict."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn


def save(model: nn.Module, path, meta: dict | None = None) -> None:
    torch.save({"config": model.config.to_dict(), "state_dict": model.state_dict(),
                "meta": meta or {}}, path)


def load(path, model_cls: type, config_cls: type) -> tuple[Any, dict]:
    """``model_cls(config_cls(**config))`` with the saved weights, and the meta dict."""
    blob = torch.load(path, map_location="cpu", weights_only=True)
    model = model_cls(config_cls(**blob["config"]))
    model.load_state_dict(blob["state_dict"])
    return model, blob.get("meta", {})

"""The ``(weight, bias)`` pairs of a torch network's linear layers, the form in which a trained
torch actor (MADDPG / MATD3's, SB3's) becomes the package's ``MLPPolicy`` (``MLPPolicy.from_layers``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from torch import nn


def linear_layers(modules: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(weight, bias)`` of every ``nn.Linear`` in ``modules``, in order."""
    return [
        (m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy()) for m in modules if isinstance(m, nn.Linear)
    ]


__all__ = ["linear_layers"]

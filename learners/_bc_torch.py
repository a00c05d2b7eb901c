"""The torch pieces of behaviour cloning (imported by :mod:`learners.bc` only when torch is).

No ``from __future__ import annotations`` here: TorchScript reads the annotations as objects.
"""


import numpy as np
import torch
from numpy.typing import NDArray

__all__ = ["Deployed", "build_mlp"]

_ACTIVATIONS: dict[str, type[torch.nn.Module]] = {
    "relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU, "gelu": torch.nn.GELU,
}


def build_mlp(sizes: tuple[int, ...], activation: str) -> torch.nn.Sequential:
    """Linear layers ``sizes[0] -> … -> sizes[-1]`` with ``activation`` between, linear output."""
    layers: list[torch.nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(_ACTIVATIONS[activation]())
    return torch.nn.Sequential(*layers)


class Deployed(torch.nn.Module):
    """The network with its standardisation: ``y = net((x − μx)/σx)·σy + μy``.

    Computes in float64 (the float32-trained weights widened), whatever the input dtype, so that
    it reproduces :meth:`learners.BehaviourCloning.predict` to round-off.
    """

    def __init__(self, net: torch.nn.Sequential, x_mean: NDArray[np.float64],
                 x_std: NDArray[np.float64], y_mean: NDArray[np.float64],
                 y_std: NDArray[np.float64]) -> None:
        super().__init__()
        self.net = net
        self.register_buffer("x_mean", torch.as_tensor(x_mean, dtype=torch.float64))
        self.register_buffer("x_std", torch.as_tensor(x_std, dtype=torch.float64))
        self.register_buffer("y_mean", torch.as_tensor(y_mean, dtype=torch.float64))
        self.register_buffer("y_std", torch.as_tensor(y_std, dtype=torch.float64))
        self.net.double()

    x_mean: torch.Tensor
    x_std: torch.Tensor
    y_mean: torch.Tensor
    y_std: torch.Tensor

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = (x.to(torch.float64) - self.x_mean) / self.x_std
        out: torch.Tensor = self.net(z) * self.y_std + self.y_mean
        return out

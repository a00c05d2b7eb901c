"""A small synthetic knee-walking dataset (the interim demo and a fixture for tests).

Knee angle follows Winter's normative curve (gaitdata/data/winter_joint_angles.csv) with per-cycle
cadence jitter and sensor noise; velocity is its derivative; vertical load is high in stance (first
~60 % of the cycle) and near zero in swing. The action is a 3-vector of stance impedance
[K N·m/rad, B N·m·s/rad, θe rad]; ``observation.in_stance`` is a bool.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from gaitdata.lerobot._format import Feature
from gaitdata.lerobot.reader import Dataset
from gaitdata.lerobot.writer import DatasetWriter

__all__ = ["EXAMPLE_FEATURES", "write_example_dataset"]

EXAMPLE_FEATURES: dict[str, Feature] = {
    "observation.state": Feature(
        "float32",
        (3,),
        names=["knee_angle_rad", "knee_velocity_rad_s", "load_z_n"],
        extra={"unit": ["rad", "rad/s", "N"]},
    ),
    "action": Feature(
        "float32",
        (3,),
        names=["stiffness_nm_per_rad", "damping_nms_per_rad", "equilibrium_rad"],
        extra={"unit": ["N*m/rad", "N*m*s/rad", "rad"]},
    ),
    "observation.in_stance": Feature("bool", (1,), names=["in_stance"], extra={"unit": ["1"]}),
}

_EPISODES: tuple[tuple[str, float, int], ...] = (
    # (task, stride period in s, number of strides)
    ("level walking, natural cadence", 1.10, 6),
    ("level walking, fast cadence", 0.95, 7),
    ("level walking, natural cadence", 1.15, 5),
)
_TOE_OFF = 0.6


def _episode(rng: np.random.Generator, period_s: float, strides: int, fps: int) -> dict[str, Any]:
    from gaitdata.gait.targets import normative_knee_curve

    t_frac, knee, _ = normative_knee_curve("natural")
    periods = period_s * (1.0 + 0.03 * rng.standard_normal(strides))
    edges = np.concatenate([[0.0], np.cumsum(periods)])
    n = int(edges[-1] * fps)
    t = np.arange(n) / fps
    stride = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, strides - 1)
    phase = (t - edges[stride]) / periods[stride]
    angle = np.interp(phase, t_frac, knee) + 0.005 * rng.standard_normal(n)
    velocity = np.gradient(angle, 1.0 / fps)
    stance = phase < _TOE_OFF
    load = np.where(stance, 700.0 * np.sin(np.pi * np.clip(phase / _TOE_OFF, 0.0, 1.0)) ** 0.5, 5.0)
    load = load + 3.0 * rng.standard_normal(n)
    imp = np.array([2.5, 0.05, 0.1]) * (1.0 + 0.1 * rng.standard_normal(3))
    action = np.where(stance[:, None], imp, imp * np.array([0.2, 0.5, 6.0]))
    return {
        "data": {
            "observation.state": np.stack([angle, velocity, load], axis=1),
            "action": action,
            "observation.in_stance": stance,
        },
        "heel_strike_s": edges[:-1].round(6).tolist(),
    }


def write_example_dataset(
    root: str | os.PathLike[str], seed: int = 0, *, fps: int = 100
) -> Dataset:
    """Write the example dataset (3 episodes, 2 tasks, ~6 s each at ``fps``) and open it.

    Per-episode metadata holds the true heel-strike times (``heel_strike_s``) and the subject.
    """
    rng = np.random.default_rng(seed)
    meta = {
        "sources": [{"path": "synthetic://gaitdata.lerobot.example", "sha256": None}],
        "mapping": None,
        "generator": {"function": "gaitdata.lerobot.write_example_dataset", "seed": seed},
    }
    with DatasetWriter(root, fps=fps, features=EXAMPLE_FEATURES, robot_type="knee_prosthesis",
                       gaitdata_meta=meta) as w:
        for i, (task, period, strides) in enumerate(_EPISODES):
            ep = _episode(rng, period, strides, fps)
            w.add_episode(ep["data"], task=task, metadata={
                "subject": f"synthetic-{i % 2 + 1}",
                "heel_strike_s": ep["heel_strike_s"],
            })
    return Dataset.open(root)

"""A fitted policy as the hip-lift robot's lift command: patient states (E, 2) -> x_r (E,)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gaitdata.errors import PolicyFormatError
from replay.systems.hip_lift.physics import Policy

__all__ = ["policy_function"]


def policy_function(policy: Any) -> Policy:
    """A fitted learner (or an artifact path) as ``states (E, 2) -> x_r (E,)``."""
    if isinstance(policy, str | Path):
        import learners

        policy = learners.load(policy)
    n_in = getattr(policy, "n_features_in_", None)
    if n_in is not None and n_in != 2:
        raise PolicyFormatError(
            f"hip-lift: the policy takes {n_in} inputs; the hip-lift robot gives it the patient "
            "state [delta_toe_x_m, sound_toe_velocity_m_s] (2 inputs) — fit it with "
            "`gait fit gmr` on a hip-lift demonstration dataset"
        )

    def act(states: np.ndarray) -> np.ndarray:
        out = np.asarray(policy.predict(states), dtype=np.float64)
        return out.reshape(states.shape[0], -1)[:, 0]

    return act

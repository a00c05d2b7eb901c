"""The paper's before/after measure: 20-cycle acclimation walks at the initial and final impedance.

papers/offline-policy-iteration-knee-prosthesis.txt, Sec. IV-A: "At the beginning and at the end of
each session, the subject had two stages of acclimation walking corresponding to the initial and
final set of parameters, respectively. Each stage consisted of 20 gait cycles. The measured knee
kinematics in the corresponding acclimation were averaged". The initial and final errors of
Sec. IV-C (4.18 ± 3.28° → 0.56 ± 0.47° in STF, …) are those averages, not single 4-cycle updates.

:func:`acclimation_errors` walks each episode's person ``cycles`` cycles under a fixed impedance
and returns the mean error per phase (eq. 3), the state the paper contrasts before and after.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from replay.systems.knee_fsm.physics import SimConfig

__all__ = ["ACCLIMATION_CYCLES", "acclimation_errors", "acclimation_seed"]

ACCLIMATION_CYCLES = 20
"""Gait cycles per acclimation stage (Sec. IV-A)."""


def acclimation_seed(seed: int, stage: int) -> int:
    """The cycle-variability seed of acclimation ``stage`` (0 initial, 1 final) of a validation run
    at ``seed``: ``SeedSequence(seed, spawn_key=(20, stage))``, a stream that neither the training
    sessions nor the validation updates (``SeedSequence(seed).spawn(2)``) draw from."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(ACCLIMATION_CYCLES, int(stage)))
    return int(ss.generate_state(1, np.uint32)[0])


def acclimation_errors(
    impedance: NDArray[np.float64],
    subjects: Sequence[int],
    seed: int,
    cycles: int = ACCLIMATION_CYCLES,
    config: SimConfig | None = None,
) -> NDArray[np.float64]:
    """Mean error per phase (E, 8) over ``cycles`` cycles walked under ``impedance`` (E, 12) SI.

    Episode ``e`` is walked by simulated person ``subjects[e]`` with cycle variability from
    ``seed``; rows are eq. (3)'s state phase-major (peak error rad, duration error fraction of the
    cycle), averaged over the cycles (NaN where a phase was never reached). ``config``: the
    simulator's (default :class:`.physics.SimConfig`, as :func:`replay.validate` walks).
    """
    from replay.systems.knee_fsm.physics import KneeFSMBatch

    imp = np.asarray(impedance, dtype=np.float64)
    ids = [int(s) for s in subjects]
    sim = KneeFSMBatch(len(ids), seed=int(seed), config=config, subjects=ids)
    return np.asarray(sim.run(imp, int(cycles)).errors.mean(axis=1), dtype=np.float64)

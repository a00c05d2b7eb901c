"""validate(subjects=...): which simulated people walk the episodes (paper: one subject)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from gaitdata.errors import ConfigError
from replay.simulated import validate


class Zero:
    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros((np.atleast_2d(x).shape[0], 12))


def test_same_subject_with_the_same_start_walks_the_same_way() -> None:
    start = validate(Zero(), "knee-fsm", episodes=1, updates=1, seed=3).trajectories.settings[0, 0]
    init = np.tile(start, (2, 1))
    same = validate(
        Zero(), "knee-fsm", episodes=2, updates=2, seed=3, initial=init, subjects=[4, 4]
    )
    other = validate(Zero(), "knee-fsm", episodes=2, updates=2, seed=3, initial=init)
    assert same.config["subjects"] == [4, 4] and other.config["subjects"] == [0, 1]
    e_same, e_other = same.trajectories.state, other.trajectories.state
    # one person, one impedance set: the two episodes differ only by cycle-to-cycle variability
    assert np.abs(e_same[0] - e_same[1]).max() < np.abs(e_other[0] - e_other[1]).max()


@pytest.mark.parametrize("bad", [[0], [0, -1], [0, 1.5]])
def test_bad_subjects_are_refused(bad: list[int]) -> None:
    with pytest.raises(ConfigError, match="subjects must list 2"):
        validate(Zero(), "knee-fsm", episodes=2, updates=1, seed=0, subjects=bad)

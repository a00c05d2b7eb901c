"""Every registered simulator: check_env with no warning filtered, and the contract's shapes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import replay.simulators as sims
from gaitdata.errors import ConfigError

NAMES = [info.name for info in sims.registered()]


@pytest.mark.parametrize("name", NAMES)
def test_check_env_without_warnings(name: str) -> None:
    env = sims.make(name).make_env()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning of gymnasium's checker fails the test
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("name", NAMES)
def test_entry_spec_and_simulator_agree(name: str) -> None:
    info = sims.get(name)
    sim = sims.make(name)
    assert sim.spec == info.spec and sim.name == name
    assert info.description and "\n" not in info.description
    d = info.to_dict()
    assert d["state"] == info.spec.state_names and d["action"] == info.spec.action_names


def test_knee_batch_runner_gives_the_spec_shapes() -> None:
    sim = sims.make("knee-fsm", {"cycles_per_update": 3})
    res = sim.batch(2, seed=0).run(np.tile(np.asarray(sim.spec.nominal), (2, 1)))
    assert res.state.shape == (2, 3, sim.spec.n_state)
    assert res.finite is not None and res.finite.shape == (2, 3)
    assert {"knee_min_rad", "knee_max_rad", "peak_torque_nm", "clipped"} <= set(res.signals)


def test_registry_refuses_duplicates_unknown_names_and_options() -> None:
    info = sims.get("knee-fsm")
    with pytest.raises(ConfigError, match="registered already"):
        sims.register("knee-fsm", info.factory, spec=info.spec, description="again")
    with pytest.raises(ConfigError, match=r"unknown simulator 'nope'.*knee-fsm"):
        sims.get("nope")
    with pytest.raises(ConfigError, match=r"unknown option 'cycles'.*cycles_per_update"):
        sims.make("knee-fsm", {"cycles": 3})
    with pytest.raises(ConfigError, match="description"):
        sims.register("x", info.factory, spec=info.spec, description="")

"""The simulator contract, run by :func:`replay.check_simulator` over every simulator of the
registry (the project's entry points and any other installed distribution's) — gymnasium's
check_env with no warning filtered, spec consistency, refusal of unknown options, the batch
runner's shapes, gate names — plus the registry's own refusals and its declared default."""

from __future__ import annotations

import numpy as np
import pytest

import replay
import replay.simulators as sims
from gaitdata import registry
from gaitdata.errors import ConfigError
from replay.check import simulator_checks

NAMES = sims.names()


@pytest.mark.parametrize("check", simulator_checks())
@pytest.mark.parametrize("name", NAMES)
def test_check_simulator(name: str, check: str) -> None:
    assert replay.check_simulator(name, checks=[check]) == [check]


def test_check_simulator_takes_a_class_or_instance_and_names_the_failure() -> None:
    info = sims.get("knee-fsm")
    assert replay.check_simulator(info.factory(), checks=["spec", "config", "gates"]) == [
        "spec", "config", "gates"]

    class Lenient(info.factory):  # type: ignore[misc,name-defined]
        def __init__(self, config: object = None) -> None:
            super().__init__({})  # accepts anything

    with pytest.raises(AssertionError, match=r"check_simulator\(Lenient\): config: an unknown"):
        replay.check_simulator(Lenient, checks=["config"])
    with pytest.raises(ConfigError, match="unknown check"):
        replay.check_simulator("knee-fsm", checks=["nope"])


def test_every_builtin_simulator_is_declared_and_the_default_is_an_alias() -> None:
    declared = registry.entries("simulators")
    assert {"knee-fsm", "ankle-aan", "hip-lift", "force-field", "transtibial"} <= set(NAMES)
    assert all(declared[n].distribution == "gaitdata" for n in NAMES)
    assert sims.DEFAULT in declared and sims.DEFAULT not in NAMES
    assert declared[sims.default_name()].target == declared[sims.DEFAULT].target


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

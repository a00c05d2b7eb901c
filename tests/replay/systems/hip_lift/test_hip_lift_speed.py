"""The fast hip-lift path gives today's trajectories: every backend against the verbatim old path.

``hip_lift_today.simulate_today`` is the simulator as it was before the compiled loop (numpy over
episodes, one Python loop over control steps, 2-D fancy indexing, the old therapist profile);
the new path (flat lookups, the masked therapist bump, :func:`run_loop` with the numba kernel or
the numpy loop) must reproduce every traced signal and every metric to 1e-9 at the same seed.
"""

from __future__ import annotations

import numpy as np
import pytest
from hip_lift_today import simulate_today
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitdata.errors import ConfigError
from replay.systems.hip_lift import HipLiftBatch, HipLiftConfig
from replay.systems.hip_lift.loop import (
    BACKENDS,
    RECORDED,
    LoopInputs,
    TherapistInputs,
    compiled_available,
    loop_compiled,
    loop_numpy,
)
from replay.systems.hip_lift.physics import HipLiftRun
from replay.systems.hip_lift.robot import RobotParams, forward
from replay.systems.hip_lift.therapist import profile

TOL = 1e-9
_TODAY: dict[tuple[str, str], HipLiftRun] = {}


def _policy(states: np.ndarray) -> np.ndarray:
    """A smooth imitation policy (patient state -> x_r, m) that moves the robot within range."""
    home_y = float(forward(RobotParams(), np.array([[-0.6, 1.9]]))[0, 1])
    return np.asarray(home_y + 0.04 + 0.3 * np.tanh(states[:, 0]) + 0.02 * states[:, 1])


def _rng(seed: int, mode: str) -> np.random.Generator:
    # the generator HipLiftBatch.run draws for the first run of ``mode``
    modes = ("unassisted", "demonstration", "imitation")
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(modes.index(mode), 0)))


def _assert_same(new: HipLiftRun, old: HipLiftRun) -> None:
    assert set(new.trace) == set(old.trace)
    for k in old.trace:
        np.testing.assert_allclose(new.trace[k], old.trace[k], rtol=0, atol=TOL, err_msg=k)
    for foot in ("affected", "sound"):
        np.testing.assert_allclose(new.min_clearance_m[foot], old.min_clearance_m[foot],
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(new.max_clearance_m[foot], old.max_clearance_m[foot],
                                   rtol=0, atol=TOL)
        np.testing.assert_array_equal(new.toe_off_s[foot], old.toe_off_s[foot])
    np.testing.assert_allclose(new.peak_rope_force_n, old.peak_rope_force_n, rtol=0, atol=TOL)
    np.testing.assert_allclose(new.peak_robot_speed_m_s, old.peak_robot_speed_m_s,
                               rtol=0, atol=TOL)
    np.testing.assert_array_equal(new.finite, old.finite)
    np.testing.assert_array_equal(new.heel_strike_s, old.heel_strike_s)


def test_the_compiled_kernel_is_installed() -> None:
    # the ``fast`` extra is part of ``all``: the equality tests below run the kernel, not a skip
    assert compiled_available()


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize(("mode", "skill"), [("unassisted", "experienced"),
                                             ("demonstration", "experienced"),
                                             ("demonstration", "inexperienced"),
                                             ("imitation", "experienced")])
def test_trajectories_equal_todays_path(backend: str, mode: str, skill: str) -> None:
    cfg = HipLiftConfig(cycles=3, therapist_skill=skill)
    policy = _policy if mode == "imitation" else None
    new = HipLiftBatch(4, seed=7, config=cfg, subjects=[0, 1, 2, 3], backend=backend).run(
        mode, policy)
    if (mode, skill) not in _TODAY:  # the slow old path once per case, for both backends
        ref_batch = HipLiftBatch(4, seed=7, config=cfg, subjects=[0, 1, 2, 3])
        _TODAY[mode, skill] = simulate_today(ref_batch, mode, policy, 3, _rng(7, mode))
    old = _TODAY[mode, skill]
    _assert_same(new, old)
    # the runs are not trivial: the robot moved and the rope pulled
    assert np.ptp(old.trace["robot_y_m"]) > 1e-3 or mode == "unassisted"
    assert np.all(old.finite)


def _therapist(rng: np.random.Generator, e: int, n: int, dt: float,
               skill: str) -> TherapistInputs:
    cyc = 1.0 + 0.1 * rng.random(e)
    hs = np.concatenate([np.zeros((e, 1)), np.cumsum(cyc[:, None] * (1 + 0.02 * rng.standard_normal(
        (e, 5))), axis=1)], axis=1)
    t = np.arange(n) * dt
    ci = np.stack([np.minimum(np.searchsorted(hs[i], t, side="right") - 1, 4) for i in range(e)])
    return TherapistInputs(
        profile=profile(skill), cycle=ci, t_s=t, heel_strike_s=hs,
        amplitude_m=0.065 * (1 + 0.5 * rng.standard_normal((e, 6))),
        shift=0.03 * rng.standard_normal((e, 6)), cycle_s=cyc,
        stance_fraction=rng.uniform(0.6, 0.63, e), lift_limit_m=float(rng.uniform(0.05, 0.15)))


@settings(max_examples=8)
@given(seed=st.integers(0, 2**31 - 1), k_lift=st.sampled_from([0.0, 311.29, 911.29]),
       demo=st.booleans(), skill=st.sampled_from(["experienced", "inexperienced"]),
       preload_n=st.sampled_from([0.0, 49.05]))
def test_kernel_equals_numpy_loop_on_random_inputs(seed: int, k_lift: float, demo: bool,
                                                   skill: str, preload_n: float) -> None:
    rng = np.random.default_rng(seed)
    e, n, dt = 3, 1500, 2e-3
    p = RobotParams()
    th0 = np.array([-0.6, 1.9]) + 0.05 * rng.standard_normal((e, 2))
    home = forward(p, th0)
    li = LoopInputs(
        true=p, nominal=p.scaled(float(rng.uniform(0.5, 1.2))), th0=th0,
        target=None if demo else home[:, 1:2] + rng.uniform(0.0, 0.1, (e, n)),
        v_target=None if demo else rng.normal(0, 0.1, (e, n)),
        therapist=_therapist(rng, e, n, dt, skill) if demo else None,
        m_d=np.array([4.94, 4.94]), b_d=np.array([300.0, 80.52]), k_d=np.array([3000.0, k_lift]),
        x_hold=float(home[0, 0]), home_y=float(home[0, 1]), k_rope=4000.0, c_rope=20.0,
        m_pat=2.0, b_pat=25.0, k_pat=80.0, k_hand=1500.0, b_hand=40.0, b_ff=80.52, dt=dt,
        rec_every=int(rng.integers(1, 6)), n_steps=n, preload_n=preload_n,
        k_below=20000.0 if preload_n else None,
    )
    rec_np, fin_np = loop_numpy(li)
    rec_nb, fin_nb = loop_compiled(li)
    np.testing.assert_allclose(rec_nb, rec_np, rtol=0, atol=TOL)
    np.testing.assert_allclose(fin_nb, fin_np, rtol=0, atol=TOL)
    if demo:  # the therapist lifted, and the clamp at the travel limit is exercised or not
        assert np.ptp(rec_np[RECORDED.index("robot_target_m")]) > 1e-3


def test_an_unknown_backend_is_one_config_error() -> None:
    with pytest.raises(ConfigError, match="backend 'cuda': expected one of " + ", ".join(BACKENDS)):
        HipLiftBatch(1, backend="cuda")


def test_without_numba_auto_runs_the_numpy_loop_and_numba_says_what_to_install() -> None:
    import subprocess
    import sys

    code = (
        "import sys\nsys.modules['numba'] = None  # as if the fast extra were not installed\n"
        "from gaitdata.errors import ConfigError\n"
        "from replay.systems.hip_lift import HipLiftBatch, HipLiftConfig\n"
        "from replay.systems.hip_lift.loop import compiled_available\n"
        "assert not compiled_available()\n"
        "run = HipLiftBatch(2, config=HipLiftConfig(cycles=1)).run('unassisted')\n"
        "assert run.finite.all()\n"
        "b = HipLiftBatch(2, config=HipLiftConfig(cycles=1), backend='numba')\n"
        "try:\n    b.run('unassisted')\n"
        "except ConfigError as err:\n    print(err.problems[0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "needs numba: pip install 'gaitdata[fast]'" in out.stdout

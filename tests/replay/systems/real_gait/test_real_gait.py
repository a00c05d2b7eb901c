"""gait demo real-gait and the open-loop-only real-gait problem, on the real files in
../shared/data/gait (known answers read independently: scipy.io / openpyxl, not our readers)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replay.logged import open_loop_arrays
from replay.systems.real_gait import MAE_LIMIT_NM_PER_KG, REAL_GAIT
from replay.systems.real_gait.evaluate import bootstrap_mean
from replay.systems.real_gait.sources import data_dir, mat_cycles, recordings_dir, winter_bands

DATA = recordings_dir()
WINTER = DATA / "winter_normative_EpicToolbox_Biomechanics_Data.xlsx"
MAT = DATA / "falisse3dpredictsim_ExperimentalData.mat"


def _winter_sheet(name: str) -> dict[str, np.ndarray]:
    import openpyxl

    wb = openpyxl.load_workbook(WINTER, read_only=True, data_only=True)
    rows = list(wb[name].iter_rows(values_only=True))
    wb.close()
    return {str(h): np.array([float(r[i]) for r in rows[1:] if r[0] is not None])
            for i, h in enumerate(rows[0])}


def test_gate_limits_are_winters_numbers() -> None:
    m = _winter_sheet("Joint Moment Natural Cadence")
    assert abs(MAE_LIMIT_NM_PER_KG - m["Ankle Std. Dev."].mean()) < 0.005
    rng = REAL_GAIT.signal_range("ankle_moment_range")
    assert rng.low is not None and rng.high is not None
    assert rng.low < (m["Ankle Mean"] - 3 * m["Ankle Std. Dev."]).min()
    assert rng.high > (m["Ankle Mean"] + 3 * m["Ankle Std. Dev."]).max()
    w = winter_bands(WINTER)
    a = _winter_sheet("Joint Angles Natural Cadence")
    assert np.allclose(np.degrees(w.angle_mean_rad[:, 1]), a["Knee Mean"])
    assert np.allclose(w.moment_sd[:, 2], m["Ankle Std. Dev."])


def test_mat_cycles_match_the_file_read_by_scipy() -> None:
    from scipy.io import loadmat

    raw = loadmat(MAT, squeeze_me=True, struct_as_record=False)["ExperimentalData"]
    q = raw.Q.subject1.Qs.all
    tq = raw.Torques.subject1.all
    cyc = mat_cycles(MAT, data_dir() / "mat-cycles.toml")
    assert len(cyc) == q.shape[2] == 11
    for k in (0, 10):
        assert np.allclose(cyc[k].angles_rad[:, 1], -np.radians(q[:, 9, k]))  # knee flexion +
        assert np.allclose(cyc[k].ankle_moment_nm_per_kg, -tq[:, 10, k] / 62.0)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0.0, 10.0), min_size=2, max_size=15), st.integers(0, 2**16))
def test_bootstrap_interval_holds_the_pooled_mean(vals: list[float], seed: int) -> None:
    sums = np.array(vals) * 3.0
    counts = np.full(len(vals), 3.0)
    b = bootstrap_mean(sums, counts, np.random.default_rng(seed), 200)
    assert b["value"] == pytest.approx(float(np.mean(vals)))
    lo, hi = b["ci95"]
    assert min(vals) - 1e-9 <= lo <= hi <= max(vals) + 1e-9


class _Const:
    def __init__(self, value: float) -> None:
        self.value = value

    def predict(self, x: Any) -> np.ndarray:
        return np.full((len(x), 1), self.value)


class _Replay:
    def __init__(self, u: np.ndarray) -> None:
        self.u = u

    def predict(self, x: Any) -> np.ndarray:
        return self.u


def test_problem_gates_in_open_loop_replay() -> None:
    cyc = mat_cycles(MAT, data_dir() / "mat-cycles.toml")
    x = np.vstack([c.state for c in cyc])
    u = np.concatenate([c.ankle_moment_nm_per_kg for c in cyc])[:, None]
    names = ["ankle_moment_nm_per_kg"]
    ok = open_loop_arrays(_Replay(u), x, u, names)
    assert [g.name for g in ok.gates] == ["finite", "prediction_error", "ankle_moment_range"]
    assert ok.passed and ok.metrics[names[0]]["mae"] == 0.0
    off = open_loop_arrays(_Const(5.0), x, u, names)
    failed = {g.name for g in off.failed_gates}
    assert failed == {"prediction_error", "ankle_moment_range"}
    rng_gate = next(g for g in off.gates if g.name == "ankle_moment_range")
    assert rng_gate.metrics["n_outside"] == len(u)
    err_gate = next(g for g in off.gates if g.name == "prediction_error")
    assert err_gate.metrics["mae_nm_per_kg"] == pytest.approx(float(np.mean(np.abs(5.0 - u))))


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    from replay.systems.real_gait.demo import real_gait_demo

    out = tmp_path_factory.mktemp("real-gait") / "demo"
    status = real_gait_demo(out, seed=0, quick=True, options={}, log=lambda s: None)
    return status, out


def test_quick_demo_report(quick: tuple[int, Path]) -> None:
    status, out = quick
    doc = json.loads((out / "report" / "report.json").read_text())
    assert status == (0 if doc["passed"] else 1)
    assert doc["sources"]["lab A"]["left"] == 10 and doc["sources"]["lab A"]["right"] == 10
    assert doc["sources"]["lab B"]["cycles"] == 11
    sets = [*doc["leave_one_cycle_out"].values(), *doc["cross_lab"].values()]
    assert set(doc["cross_lab"]) == {"lab A -> lab B", "lab B -> lab A"}
    for ev in sets:
        for learner, joints in (("bc", ["ankle_moment_nm_per_kg"]),
                                ("phase_mean", ["ankle_moment_nm_per_kg"]),
                                ("gmr", ["hip_angle_rad", "knee_angle_rad", "ankle_angle_rad"])):
            for j in joints:
                e = ev["mae"][learner][j]["mae"]
                lo, hi = e["ci95"]
                assert 0 < lo <= e["value"] <= hi and math.isfinite(hi)
                assert len(ev["mae"][learner][j]["per_phase"]) == 10
        for j, c in ev["gmr_coverage_2sd"].items():
            assert 0.0 <= c["ci95"][0] <= c["value"] <= c["ci95"][1] <= 1.0, j
    # the cross-lab held-out set is every cycle of the other lab, sample for sample
    assert doc["cross_lab"]["lab A -> lab B"]["mae"]["bc"]["ankle_moment_nm_per_kg"]["mae"][
        "n_samples"] == 11 * 100
    by_side = doc["cross_lab"]["lab B -> lab A"]["by_side"]
    assert by_side["left"]["mae"]["bc"]["ankle_moment_nm_per_kg"]["mae"]["n_cycles"] == 10
    assert "by_side" not in doc["cross_lab"]["lab A -> lab B"]  # lab B: right cycles only
    for f in doc["figures"].values():
        assert Path(f).stat().st_size > 10_000
    assert doc["replay"]["lab A -> lab B"]["n_samples"] == 1100


def test_gait_replay_on_a_held_out_dataset(quick: tuple[int, Path],
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from gaitdata.cli import main

    _, out = quick
    doc = json.loads((out / "report" / "report.json").read_text())
    rc = main(["replay", str(out / "policy" / "bc-lab-a"), "--dataset",
               str(out / "dataset" / "lab-b-cycles"), "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == (0 if rep["passed"] else 1)
    assert [g["name"] for g in rep["gates"]] == ["finite", "prediction_error",
                                                 "ankle_moment_range"]
    assert rep["metrics"] == doc["replay"]["lab A -> lab B"]["metrics"]
    assert set(rep["per_phase"]) == {f"{10 * b}-{10 * b + 10} %" for b in range(10)}


def test_c3d_cycles_take_each_sides_own_strikes_and_features(quick: tuple[int, Path]) -> None:
    """Known answer read with ezc3d directly: every cycle of a side runs between that side's
    consecutive foot strikes and carries that side's ankle moment (N·mm/kg / 1000)."""
    import ezc3d

    from gaitdata.lerobot import Dataset
    from replay.systems.real_gait.sources import c3d_cycles

    _, out = quick
    cycles = c3d_cycles(Dataset.open(out / "dataset" / "c3d"))
    c = ezc3d.c3d(str(DATA / "gaitalytics_treadmill_events.c3d"))
    p = c["parameters"]
    first = int(c["header"]["points"]["first_frame"])
    times = np.asarray(p["EVENT"]["TIMES"]["value"], dtype=np.float64)
    labels = list(p["POINT"]["LABELS"]["value"])
    for side in ("Left", "Right"):
        strikes = sorted(
            round(times[0, i] * 6000 + times[1, i] * 100) - first
            for i, (ctx, lab) in enumerate(zip(p["EVENT"]["CONTEXTS"]["value"],
                                               p["EVENT"]["LABELS"]["value"], strict=True))
            if ctx == side and lab == "Foot Strike")
        moment = c["data"]["points"][0, labels.index(f"{side[0]}AnkleMoment"), :] / 1000.0
        knee = np.radians(c["data"]["points"][0, labels.index(f"{side[0]}KneeAngles"), :])
        mine = [cy for cy in cycles if cy.side == side.lower()]
        assert len(mine) == len(strikes) - 1
        for cy, a, b in zip(mine, strikes[:-1], strikes[1:], strict=True):
            assert cy.n == b - a
            assert np.allclose(cy.ankle_moment_nm_per_kg, moment[a:b], atol=1e-6)
            assert np.allclose(cy.angles_rad[:, 1], knee[a:b], atol=1e-6)


def test_cross_lab_reference_recomputed_from_the_raw_files(quick: tuple[int, Path]) -> None:
    """report.json's lab A -> lab B phase-mean MAE, recomputed here: lab A's ankle moments binned
    per 2 % of the cycle, interpolated at lab B's phases, against the MAT file read by scipy."""
    from scipy.io import loadmat

    from gaitdata.lerobot import Dataset
    from replay.systems.real_gait.sources import c3d_cycles

    _, out = quick
    doc = json.loads((out / "report" / "report.json").read_text())
    a = c3d_cycles(Dataset.open(out / "dataset" / "c3d"))
    ph = np.concatenate([c.phase for c in a])
    y = np.concatenate([c.ankle_moment_nm_per_kg for c in a])
    means = [y[(ph >= b / 50) & (ph < (b + 1) / 50)].mean() for b in range(50)]
    tq = loadmat(MAT, squeeze_me=True, struct_as_record=False)["ExperimentalData"].Torques
    meas = -tq.subject1.all[:, 10, :] / 62.0                   # (100, 11), plantarflexor +
    pred = np.interp(np.arange(100) / 100, (np.arange(50) + 0.5) / 50, means, period=1.0)
    want = float(np.mean(np.abs(pred[:, None] - meas)))
    got = doc["cross_lab"]["lab A -> lab B"]["mae"]["phase_mean"]["ankle_moment_nm_per_kg"]
    assert got["mae"]["value"] == pytest.approx(want, rel=1e-6)


def test_coverage_of_an_exact_gaussian_band_is_nominal() -> None:
    from replay.systems.real_gait.evaluate import Held, coverage_summary
    from replay.systems.real_gait.sources import Cycle

    rng = np.random.default_rng(3)
    n, k = 200, 40
    cycles = [Cycle("lab", "right", i, np.arange(n) / n, rng.standard_normal((n, 3)),
                    np.zeros((n, 3)), np.zeros(n)) for i in range(k)]
    h = Held(cycles, [np.zeros(n)] * k, [np.zeros(n)] * k, [np.zeros((n, 3))] * k,
             [np.ones((n, 3))] * k)
    cov = coverage_summary(h, seed=0, n_boot=500)
    se = math.sqrt(0.9545 * 0.0455 / (n * k))                  # independent samples
    for c in cov.values():
        lo, hi = c["ci95"]
        assert abs(c["value"] - 0.9545) < 4 * se               # fails with p ~ 6e-5
        assert lo <= c["value"] <= hi and 2 * se < hi - lo < 8 * se


def test_the_recipe_bc_toml_is_the_demos_configuration() -> None:
    import tomllib

    from replay.systems.real_gait.evaluate import BC_CONFIG

    cfg = tomllib.loads((data_dir() / "bc.toml").read_text(encoding="utf-8"))
    frames = cfg.pop("frames")
    assert cfg.pop("seed") == 0 and frames == {"x": ["observation.state"], "y": ["action"]}
    assert {**cfg, "hidden_sizes": tuple(cfg["hidden_sizes"])} == BC_CONFIG

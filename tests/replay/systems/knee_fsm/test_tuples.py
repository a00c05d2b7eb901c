"""The knee's tuples (x, u, x') from gait cycles (hook ``knee-fsm.tuples`` behind
``gaitdata.tuples.extract``): known answers on a synthetic dataset with designed control points and
action blocks; normalisation, the TOML config, the parquet round trip, `gait tuples`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitdata.errors import ConfigError
from gaitdata.lerobot import Dataset
from gaitdata.tuples import TuplesConfig, TupleSet, extract
from replay.systems.knee_fsm.problem import IMPEDANCE_PARAMS, PHASES, STATE_NAMES
from replay.systems.knee_fsm.synthetic import synthetic_knee_session, write_synthetic_knee_dataset
from replay.systems.knee_fsm.targets import target_points

CFG = {
    "knee": "observation.state.knee_angle",
    "events": "heel_strike",
    "fsm": "observation.fsm_phase",
    "action": "action",
    "average": 3,
}


@pytest.fixture(scope="module")
def knee_ds(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    # 20 cycles; the action changes at the heel strikes of cycles 5, 10, 15 and inside cycle 7
    s = synthetic_knee_session(20, seed=4, block=5, change_inside=(7,))
    root = write_synthetic_knee_dataset(tmp_path_factory.mktemp("tup") / "ds", [s])
    return Dataset.open(root), s


def design_state(s, cycles: list[int]) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Mean designed (ΔP, ΔD) per phase over the given cycles: shape (4, 2)."""
    tgt = target_points()
    out = []
    for k in cycles:
        a, b = s.hs_frames[k], s.hs_frames[k + 1]
        pts = s.points[k].copy()
        pts[:, 1] = (pts[:, 1] - a) / (b - a)
        out.append(pts - tgt)
    return np.asarray(np.mean(out, axis=0), dtype=np.float64)


def design_action(s, k: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.asarray(s.action[s.hs_frames[k] + 2].reshape(4, 3))  # (phase, parameter)


# windows with average = 3: [0 1 2] (full) [3 4] (action changes at 5) [5 6] (7 excluded)
# [8 9] [10 11 12] (full) [13 14] [15 16 17] (full) [18 19]; no tuple across the excluded cycle 7
WINDOWS = [[0, 1, 2], [3, 4], [5, 6], [8, 9], [10, 11, 12], [13, 14], [15, 16, 17], [18, 19]]
PAIRS = [(0, 1, True), (1, 2, False), (3, 4, False), (4, 5, True), (5, 6, False), (6, 7, True)]


def test_known_answer_tuples(knee_ds) -> None:  # type: ignore[no-untyped-def]
    ds, s = knee_ds
    ts = extract(ds, CFG)
    assert ts.state_names == list(STATE_NAMES) and ts.action_names == list(IMPEDANCE_PARAMS)
    assert len(ts) == len(PAIRS) * 4
    for j, p in enumerate(PHASES):
        sel = ts.select(p)
        assert len(sel) == len(PAIRS)
        for row, (i, i2, split) in enumerate(PAIRS):
            w, w2 = WINDOWS[i], WINDOWS[i2]
            np.testing.assert_allclose(sel.x[row], design_state(s, w)[j], atol=1e-12)
            np.testing.assert_allclose(sel.x_next[row], design_state(s, w2)[j], atol=1e-12)
            du = np.zeros(3) if split else design_action(s, w2[0])[j] - design_action(s, w[0])[j]
            np.testing.assert_allclose(sel.u[row], du, atol=1e-15)
            assert (sel.cycle_start[row], sel.cycle_end[row]) == (w[0], w2[-1])
    assert np.count_nonzero(np.abs(ts.u).sum(axis=1)) == 3 * 4  # three action changes × 4 phases
    prov = ts.provenance
    assert prov["dataset"] == str(Path(ds.root).resolve()) and len(prov["dataset_sha256"]) == 64
    assert prov["config"]["average"] == 3 and prov["event_source"] == "logged"


def test_contact_events_give_the_same_tuples(knee_ds) -> None:  # type: ignore[no-untyped-def]
    ds, _s = knee_ds
    cfg = dict(CFG)
    del cfg["events"]
    cfg["contact"] = "observation.state.load_z"
    ts, ref = extract(ds, cfg), extract(ds, CFG)
    np.testing.assert_array_equal(ts.cycle_start, ref.cycle_start)
    # the control point angles are the same; times shift by the sub-frame heel-strike timing
    np.testing.assert_allclose(ts.x[:, 0], ref.x[:, 0], atol=1e-12)
    np.testing.assert_allclose(ts.x[:, 1], ref.x[:, 1], atol=0.01)
    np.testing.assert_allclose(ts.u, ref.u)


def test_normalisation_per_phase_and_global(knee_ds, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    ds, _ = knee_ds
    raw = extract(ds, CFG)
    per = extract(ds, {**CFG, "normalize": True})
    glo = extract(ds, {**CFG, "normalize": True, "normalize_scope": "global"})
    for ts in (per, glo):
        assert np.abs(ts.x).max() <= 1.0 and np.abs(ts.x_next).max() <= 1.0
        assert np.abs(ts.u).max() <= 1.0
        for a, b in zip(ts.denormalize(), (raw.x, raw.u, raw.x_next), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-15)
    assert glo.x_scale is not None and per.x_scale is None and per.phase_x_scale is not None
    stf = raw.select("STF")
    stf_scale = per.select("STF").x_scale
    assert stf_scale is not None
    np.testing.assert_allclose(stf_scale, np.abs(np.r_[stf.x, stf.x_next]).max(axis=0))
    # saved and loaded with the per-phase normaliser (extra metadata keys, same format version)
    back = TupleSet.load(per.save(tmp_path / "t.parquet"))
    assert back.phase_x_scale is not None
    np.testing.assert_allclose(back.phase_x_scale["SWF"], per.phase_x_scale["SWF"])
    swe_back, swe = back.select("SWE").u_scale, per.select("SWE").u_scale
    assert swe_back is not None and swe is not None
    np.testing.assert_allclose(swe_back, swe)
    np.testing.assert_allclose(back.denormalize()[1], raw.u)
    assert back.provenance == per.provenance


def test_config_from_toml_reports_every_problem(tmp_path: Path) -> None:
    good = tmp_path / "good.toml"
    good.write_text('knee = "observation.state.knee_angle"\ncontact = "observation.state.load_z"\n'
                    'fsm = "observation.fsm_phase"\naction = "action"\naverage = 7\n'
                    'normalize = true\ntarget = "winter"\n')
    cfg = TuplesConfig.from_toml(good)
    assert cfg.average == 7 and cfg.normalize and cfg.contact == "observation.state.load_z"
    bad = tmp_path / "bad.toml"
    bad.write_text('colour = "red"\naverage = 0\nnormalize = "yes"\ncontact = "a"\nevents = "b"\n'
                   'normalize_scope = "episode"\n')
    with pytest.raises(ConfigError) as ei:
        TuplesConfig.from_toml(bad)
    text = "\n".join(ei.value.problems)
    assert len(ei.value.problems) == 5
    for word in ("colour", "average", "normalize must", "normalize_scope", "either contact"):
        assert word in text
    assert all(str(bad) in p for p in ei.value.problems)
    broken = tmp_path / "broken.toml"
    broken.write_text("average = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        TuplesConfig.from_toml(broken)


def test_missing_action_feature_is_a_clear_error(knee_ds) -> None:  # type: ignore[no-untyped-def]
    ds, _ = knee_ds
    with pytest.raises(ConfigError, match="no action feature 'impedance'"):
        extract(ds, {**CFG, "action": "impedance"}, problem="knee-fsm")
    # without a problem (none given, none inferable from the action names) the error says how
    with pytest.raises(ConfigError, match=r"which system's tuples\?.*problems with tuples: "):
        extract(ds, {**CFG, "action": "impedance"})
    with pytest.raises(ConfigError, match="registers no tuples hook"):
        extract(ds, CFG, problem="force-field")


def test_the_problem_is_inferred_named_or_configured(knee_ds) -> None:  # type: ignore[no-untyped-def]
    ds, _ = knee_ds
    ref = extract(ds, CFG)  # inferred: the action names are the knee's impedance parameters
    assert ref.provenance["problem"] == "knee-fsm" and "problem" not in ref.provenance["config"]
    for ts in (extract(ds, CFG, problem="knee-fsm"), extract(ds, {**CFG, "problem": "knee-fsm"})):
        np.testing.assert_array_equal(ts.x, ref.x)
        np.testing.assert_array_equal(ts.u, ref.u)


def test_gait_tuples_command(knee_ds, run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    ds, _ = knee_ds
    cfg = tmp_path / "tuples.toml"
    cfg.write_text("\n".join(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v}"
                             for k, v in CFG.items()) + "\nnormalize = true\n")
    out = tmp_path / "t.parquet"
    status, stdout, err = run_gait("tuples", ds.root, "--config", cfg, "--out", out, "--json")
    assert status == 0, err
    doc = json.loads(stdout)
    assert doc["tuples"] == 24 and doc["phases"]["SWF"]["tuples"] == 6
    ts = TupleSet.load(out)
    assert len(ts) == 24
    mean_abs = np.abs(ts.denormalize()[0][ts.phase == "STF"]).mean(axis=0)
    np.testing.assert_allclose(list(doc["phases"]["STF"]["mean_abs_x"].values()), mean_abs)
    status, stdout, err = run_gait("tuples", ds.root, "--config", cfg, "--out", out)
    assert status == 0 and "STE: 6 tuples" in stdout
    (tmp_path / "bad.toml").write_text("average = -1\n")
    status, stdout, err = run_gait("tuples", ds.root, "--config", tmp_path / "bad.toml",
                                   "--out", tmp_path / "x.parquet")
    assert status == 2 and "average" in err and not (tmp_path / "x.parquet").exists()


def test_falisse_cycles_as_the_target(knee_ds, gait_data_dir: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Any normalised cycle can be the target: the mean knee cycle of the Falisse subject (11
    cycles, 100 points from heel strike, OpenSim sign: flexion negative, degrees)."""
    import scipy.io as sio

    from gaitdata.gait import load_target_cycle
    from replay.systems.knee_fsm.targets import target_points_from_cycle

    m = sio.loadmat(gait_data_dir / "falisse3dpredictsim_ExperimentalData.mat",
                    squeeze_me=True, struct_as_record=False)
    qs = m["ExperimentalData"].Q.subject1.Qs
    knee = -np.deg2rad(qs.mean[:, list(qs.colheaders).index("knee_angle")])
    csv = tmp_path / "falisse_knee.csv"
    rows = "".join(f"{i / 100},{float(v)!r}\n" for i, v in enumerate(knee))
    csv.write_text("t_frac,knee_rad\n" + rows)
    t, v = load_target_cycle(csv)
    tp = target_points_from_cycle(t, v)
    deg = np.rad2deg(tp[:, 0])
    # stance peak ~28° at 16 %, swing peak ~66° at 75 % (Winter: 21.7° at 14 %, 64.9° at 72 %)
    assert 20 < deg[0] < 35 and 0.10 < tp[0, 1] < 0.22
    assert 60 < deg[2] < 72 and 0.68 < tp[2, 1] < 0.80
    ds, _ = knee_ds
    winter = extract(ds, CFG)
    falisse = extract(ds, {**CFG, "target": str(csv)})
    shift = target_points() - tp  # (4, 2): x_falisse = x_winter + (winter target - falisse target)
    for j, p in enumerate(PHASES):
        np.testing.assert_allclose(falisse.select(p).x, winter.select(p).x + shift[j], atol=1e-12)
    np.testing.assert_allclose(falisse.u, winter.u)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,knee\n0,np.float64(0.2)\n0.5,0.1\n")
    with pytest.raises(ConfigError, match="non-numeric value"):
        extract(ds, {**CFG, "target": str(bad)})

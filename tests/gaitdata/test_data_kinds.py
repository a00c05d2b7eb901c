"""The three data kinds learners fit: frames (from a dataset's features), tuples (with a cost
column) and trials — round trips, units from the dataset's declarations, clear refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gaitdata.errors import ConfigError, DatasetFormatError
from gaitdata.frames import Frames, select
from gaitdata.lerobot import write_example_dataset
from gaitdata.trials import TrialSet
from gaitdata.tuples import TupleSet


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    return write_example_dataset(tmp_path_factory.mktemp("ex") / "ds")


def test_frames_select_named_indexed_and_whole_features(example) -> None:  # type: ignore[no-untyped-def]
    fr = select(example, x=["observation.state.knee_angle_rad", "observation.state[2]"],
                y=["action"])
    assert fr.x_names == ["observation.state.knee_angle_rad", "observation.state.load_z_n"]
    assert fr.x_units == ["rad", "N"]  # the dataset's declared units, not name suffixes
    assert fr.y_names == [f"action.{n}" for n in
                          ("stiffness_nm_per_rad", "damping_nms_per_rad", "equilibrium_rad")]
    assert fr.y_units == ["N*m/rad", "N*m*s/rad", "rad"]
    state = example.to_numpy("observation.state")
    np.testing.assert_array_equal(fr.X[:, 0], state[:, 0].astype(np.float64))
    np.testing.assert_array_equal(fr.X[:, 1], state[:, 2].astype(np.float64))
    assert len(fr) == example.num_frames and fr.episodes == [0, 1, 2]
    one = select(example, x=["observation.state"], y=["action"], episodes=[1])
    assert set(one.episode.tolist()) == {1} and one.frame_index[0] == 0
    np.testing.assert_array_equal(fr.select_episodes([1]).X[:, 0], one.X[:, 0])
    assert fr.provenance["dataset_sha256"]


def test_frames_refuse_unknown_columns_all_at_once(example) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError) as exc:
        select(example, x=["observation.state.ankle", "nope[0]"], y=["action[7]"])
    assert len(exc.value.problems) == 3
    assert "observation.state.ankle" in exc.value.problems[0]
    with pytest.raises(ConfigError, match="lists of feature names"):
        select(example, x="observation.state", y=["action"])  # type: ignore[arg-type]
    with pytest.raises(DatasetFormatError, match="x names"):
        Frames(X=np.zeros((3, 2)), Y=np.zeros((3, 1)), x_names=["a"], y_names=["b"])


def test_tuples_keep_cost_and_units_and_old_files_load(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=(6, 3)), rng.normal(size=(6, 1))
    ts = TupleSet(x=x, u=u, x_next=x + 0.1, state_names=["e_phi", "e_p_rad", "e_rms_rad"],
                  action_names=["d_deg"], cost=np.arange(6.0),
                  state_units=["rad", "rad", "rad"], action_units=["deg"])
    back = TupleSet.load(ts.save(tmp_path / "t.parquet"))
    np.testing.assert_array_equal(back.cost, np.arange(6.0))
    assert back.state_units == ["rad", "rad", "rad"] and back.action_units == ["deg"]
    np.testing.assert_array_equal(back.select("").cost, np.arange(6.0))
    # a file written before the cost column existed loads with NaN cost
    table = pq.read_table(tmp_path / "t.parquet").drop(["cost"])
    pq.write_table(table, tmp_path / "old.parquet")
    assert np.isnan(TupleSet.load(tmp_path / "old.parquet").cost).all()
    with pytest.raises(DatasetFormatError, match="cost has 2 values for 6 tuples"):
        TupleSet(x=x, u=u, x_next=x, state_names=["a", "b", "c"], action_names=["d"],
                 cost=np.zeros(2))


@settings(max_examples=25, deadline=None)
@given(
    params=arrays(np.float64, (7, 2), elements=st.floats(-1e3, 1e3)),
    y=arrays(np.float64, (7,), elements=st.floats(-1e3, 1e3)),
    suffix=st.sampled_from([".csv", ".parquet"]),
)
def test_trials_round_trip(params: np.ndarray, y: np.ndarray, suffix: str,
                           tmp_path_factory: pytest.TempPathFactory) -> None:
    tr = TrialSet(params=params, outcomes=np.column_stack([y, 2 * y]),
                  param_names=["lambda", "beta"], outcome_names=["J", "EG"],
                  param_units=["1", "1"], outcome_units=["1", "J"],
                  subject=np.repeat([0, 1], [3, 4]))
    path = tr.save(tmp_path_factory.mktemp("tr") / f"trials{suffix}")
    back = TrialSet.load(path)
    np.testing.assert_array_equal(back.params, params)
    np.testing.assert_array_equal(back.outcome, y)
    assert back.param_names == ["lambda", "beta"] and back.outcome_names == ["J", "EG"]
    assert back.subject.tolist() == [0, 0, 0, 1, 1, 1, 1] and back.trial.tolist() == list(range(7))
    if suffix == ".parquet":
        assert back.outcome_units == ["1", "J"]
    assert len(back.select(1)) == 4


def test_trial_file_without_param_columns_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "t.csv"
    p.write_text("lambda,J\n0.1,1.0\n")
    with pytest.raises(DatasetFormatError, match=r"param\.<name> and outcome\.<name>"):
        TrialSet.load(p)


def test_trial_file_with_text_subject_ids_is_one_line_not_a_traceback(
    run_gait, tmp_path: Path  # type: ignore[no-untyped-def]
) -> None:
    p = tmp_path / "trials.csv"
    p.write_text("subject,trial,param.lambda,outcome.J\np07,0,0.1,1.0\np07,1,0.5,2.0\n")
    with pytest.raises(DatasetFormatError, match=r"subject must be whole numbers.*'p07'"):
        TrialSet.load(p)
    status, _, err = run_gait("fit", "gp", p, "--out", tmp_path / "gp")
    assert status == 2 and "Traceback" not in err
    assert err.count("\n") == 1 and "subject must be whole numbers" in err
    assert not (tmp_path / "gp").exists()


def test_gait_fit_refuses_data_of_the_wrong_kind(example, run_gait, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    status, _, err = run_gait("fit", "pi", example.root, "--out", tmp_path / "p")
    assert status == 2 and "dataset directory" in err and "gait tuples" in err
    status, _, err = run_gait("fit", "pi", tmp_path / "none.parquet", "--out", tmp_path / "p")
    assert status == 2 and "no such file" in err
    status, _, err = run_gait("fit", "pi")
    assert status == 2 and "missing DATA, --out" in err
    status, out, _ = run_gait("fit", "--list")
    lines = out.splitlines()
    assert status == 0 and any(ln.startswith("pi ") and "[tuples]" in ln for ln in lines)
    assert any(ln.startswith("gmr ") and "[frames]" in ln for ln in lines)
    assert any(ln.startswith("gp ") and "[trials]" in ln for ln in lines)

"""gaitdata.mapping: parsing, defaults, and all-at-once validation of the TOML mapping."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitdata.errors import MappingError
from gaitdata.mapping import Mapping
from gaitdata.recording import EventSpec, FieldRef, TimeSpec

ISSUE_EXAMPLE = """
fps = 100
task = "treadmill walking 1.0 m/s"
robot_type = "knee_prosthesis"
clock = "header"
episode_gap_s = 0.5

[features."observation.state"]
knee_angle = { topic = "/knee/joint_states", field = "position", key = "knee", unit = "rad" }
knee_velocity = { topic = "/knee/joint_states", field = "velocity[0]", unit = "rad/s" }
load_z = { topic = "/load_cell", field = "wrench.force.z", scale = -1.0, unit = "N" }

[features.action]
stiffness = { topic = "/impedance", field = "data[0]", interp = "hold" }
"""


F = "fps = 10\n"
X = "[features.x]\n"
OK = "a = { topic = '/t', field = 'v' }\n"
BASE = F + X + OK


def write(tmp_path: Path, text: str, name: str = "m.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def problems_of(tmp_path: Path, text: str) -> list[str]:
    with pytest.raises(MappingError) as exc:
        Mapping.load(write(tmp_path, text))
    return exc.value.problems


def test_issue_example_parses_with_names_units_and_defaults(tmp_path: Path) -> None:
    m = Mapping.load(write(tmp_path, ISSUE_EXAMPLE))
    assert m.fps == 100
    assert m.task == "treadmill walking 1.0 m/s"
    assert m.robot_type == "knee_prosthesis"
    assert m.clock == "header"
    assert m.episode_gap_s == 0.5
    state = m.features["observation.state"]
    assert state.names == ["knee_angle", "knee_velocity", "load_z"]
    assert state.units == ["rad", "rad/s", "N"]
    assert state.dtype == "float32"
    assert state.shape == (3,)
    assert [d.interp for d in state.dims] == ["linear", "linear", "linear"]
    assert state.dims[2].scale == -1.0 and state.dims[2].offset == 0.0
    assert state.dims[0].ref == FieldRef("/knee/joint_states", "position", "knee")
    action = m.features["action"]
    assert action.dims[0].interp == "hold"
    assert m.field_refs() == [
        FieldRef("/knee/joint_states", "position", "knee"),
        FieldRef("/knee/joint_states", "velocity[0]"),
        FieldRef("/load_cell", "wrench.force.z"),
        FieldRef("/impedance", "data[0]"),
    ]


def test_minimal_mapping_defaults(tmp_path: Path) -> None:
    m = Mapping.load(write(tmp_path, 'fps = 50\n[features.x]\na = { topic = "/t", field = "v" }\n'))
    assert m.task is None and m.task_for("/data/session_07.mcap") == "session_07"
    assert m.robot_type is None
    assert m.clock == "header"
    assert m.episode_gap_s is None
    assert m.time is None and m.events == ()
    assert m.features["x"].units == [None]


def test_int_and_bool_features_default_to_hold(tmp_path: Path) -> None:
    m = Mapping.load(
        write(
            tmp_path,
            """
fps = 10
[features.fsm]
dtype = "int64"
state = { topic = "/fsm", field = "data" }
[features.contact]
on = { topic = "/c", field = "data", dtype = "bool" }
near = { topic = "/c", field = "other", interp = "nearest" }
""",
        )
    )
    assert m.features["fsm"].dtype == "int64"
    assert m.features["fsm"].dims[0].interp == "hold"
    assert m.features["contact"].dtype == "bool"  # one dim's dtype sets the feature's
    assert [d.interp for d in m.features["contact"].dims] == ["hold", "nearest"]


def test_every_problem_reported_at_once_with_file_and_key_path(tmp_path: Path) -> None:
    probs = problems_of(
        tmp_path,
        """
fps = 100.5
clock = "wall"
episode_gap_s = -1
colour = "blue"
[features."observation.state"]
knee_angle = { topic = "/k", field = "position", interp = "cubic" }
load = { topic = "/l", field = "f", scale = "big", extra = 1 }
[features.action]
stiffness = { field = "data[0]" }
""",
    )
    where = str(tmp_path / "m.toml")
    assert all(p.startswith(where + ": ") for p in probs), probs
    text = "\n".join(probs)
    assert (
        f'{where}: features."observation.state".knee_angle.interp: "cubic" is not one of '
        "linear, hold, nearest" in probs
    )
    assert "fps: 100.5 is not an integer frame rate" in text
    assert 'clock: "wall" is not one of header, log' in text
    assert "episode_gap_s: -1 is not a positive number of seconds" in text
    assert "colour: unknown key" in text
    assert 'features."observation.state".load.scale: "big" is not a finite number' in text
    assert 'features."observation.state".load.extra: unknown key' in text
    assert "features.action.stiffness.topic: missing" in text
    assert len(probs) == 8


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (X + OK, "fps: missing"),
        ("fps = 0\n" + X + OK, "fps: 0 is not a positive"),
        ("fps = true\n" + X + OK, "fps: true is not an integer"),
        ("fps = 100.0\n" + X + OK, "use fps = 100"),
        (F, "features: missing"),
        (F + "[features]\n", "features: is empty"),
        (F + X, "features.x: has no dimensions"),
        (F + "[features.timestamp]\n" + OK, '"timestamp" is a column the dataset writer adds'),
        (F + '[features."events.hs"]\n' + OK, "reserved for the [events] section"),
        (F + '[features."a/b"]\n' + OK, "may not contain '/'"),
        (F + X + "\" a\" = { topic = '/t', field = 'v' }\n", "surrounding whitespace"),
        (F + X + "a = { topic = '/t', field = '' }\n", "x.a.field: expected a non-empty"),
        (F + X + "a = { topic = 3, field = 'v' }\n", "x.a.topic: expected a string"),
        (F + X + "a = { topic = '/t', field = 'v', key = 4 }\n", "x.a.key: expected"),
        (F + X + "a = { topic = '/t', field = 'v', unit = 1 }\n", "x.a.unit: expected"),
        (
            F + X + "a = { topic = '/t', field = 'v', offset = nan }\n",
            "x.a.offset: nan is not a finite number",
        ),
        (
            F + X + "a = { topic = '/t', field = 'v', dtype = 'float16' }\n",
            'x.a.dtype: "float16" is not one of float32, float64, int64, bool',
        ),
        (F + X + "dtype = 'int32'\n" + OK, 'x.dtype: "int32" is not one of'),
        (
            F + X + "a = { topic = '/t', field = 'v', dtype = 'int64' }\n"
            "b = { topic = '/t', field = 'w', dtype = 'float64' }\n",
            "x: dimensions ask for different dtypes",
        ),
        (
            F + X + "dtype = 'float64'\na = { topic = '/t', field = 'v', dtype = 'int64' }\n",
            'x.a.dtype: "int64" differs from the feature dtype "float64"',
        ),
        (
            F + X + "a = { topic = '/t', field = 'v', dtype = 'bool', interp = 'linear' }\n",
            '"linear" cannot be used for a bool feature',
        ),
        (
            F + X + "a = { topic = '/t', field = 'v', dtype = 'int64', scale = 2.0 }\n",
            "x.a.scale: applies to float features only",
        ),
        (F + X + "a = 3\n", "x.a: expected an inline table"),
        (F + X + OK + "unit = 'rad'\n", "'unit' belongs inside a dimension"),
        (F + "features = 3\n", "features: expected tables"),
        (F + "task = ''\n" + X + OK, "task: must not be empty"),
        (F + "robot_type = 5\n" + X + OK, "robot_type: expected a string"),
        (BASE + "[time]\nunit = 'min'\nfield = 't'\n", 'time.unit: "min" is not one of s, ms'),
        (BASE + "[time]\nunit = 's'\n", "time: needs field"),
        (BASE + "[time]\nrate_hz = -3\n", "time.rate_hz: -3 is not a positive sample rate"),
        (BASE + "[time]\nfield = 't'\nzone = 1\n", "time.zone: unknown key"),
        (
            BASE + "[events]\nhs = { topic = '/e', field = 'f', kind = 'edge' }\n",
            'events.hs.kind: "edge" is not one of time, flag',
        ),
        (BASE + "[events]\nhs = { topic = '/e' }\n", "events.hs.field: missing"),
        (BASE + "[events]\n\"h.s\" = { topic = '/e', field = 'f' }\n", "an event name may use"),
    ],
)
def test_each_rule(tmp_path: Path, text: str, expected: str) -> None:
    probs = problems_of(tmp_path, text)
    assert any(expected in p for p in probs), probs
    assert all(p.startswith(str(tmp_path / "m.toml") + ": ") for p in probs)


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    probs = problems_of(tmp_path, "fps = = 3\n")
    assert len(probs) == 1 and "not valid TOML" in probs[0] and "m.toml" in probs[0]
    with pytest.raises(MappingError, match="mapping file not found"):
        Mapping.load(tmp_path / "nope.toml")


def test_time_events_and_round_trip(tmp_path: Path) -> None:
    m = Mapping.load(
        write(
            tmp_path,
            """
fps = 200
clock = "log"
[features."observation.state"]
dtype = "float64"
fz = { topic = "LoadCell", field = "Fz", unit = "N", scale = 2.0, offset = -1.5, interp = "hold" }
[features.fsm]
s = { topic = "ControllerOutputs", field = "state", dtype = "int64" }
[time]
topic = "ControllerOutputs"
field = "time_out"
unit = "ms"
[time.per_topic]
LoadCell = "t"
[events]
heel_strike = { topic = "ControllerOutputs", field = "HS", kind = "flag" }
rfs = { topic = "events", field = "Right Foot Strike" }
""",
        )
    )
    assert m.time == TimeSpec("ControllerOutputs", "time_out", "ms", per_topic={"LoadCell": "t"})
    assert m.events == (
        EventSpec("heel_strike", "ControllerOutputs", "HS", "flag"),
        EventSpec("rfs", "events", "Right Foot Strike", "time"),
    )
    assert m.event_feature_names() == ["events.heel_strike", "events.rfs"]
    again = Mapping.from_dict(m.to_dict(), source="stored")
    assert again == m
    assert again.to_dict() == m.to_dict()


def test_from_dict_reports_source_name() -> None:
    with pytest.raises(MappingError) as exc:
        Mapping.from_dict({"fps": "fast", "features": {}}, source="gaitdata.json")
    assert exc.value.problems[0].startswith("gaitdata.json: fps:")
    assert len(exc.value.problems) == 2


_names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_0123456789", min_size=1, max_size=8)


@given(
    fps=st.integers(min_value=1, max_value=10_000),
    dims=st.lists(_names, min_size=1, max_size=6, unique=True),
    dtype=st.sampled_from(["float32", "float64", "int64", "bool"]),
    gap=st.one_of(st.none(), st.floats(min_value=1e-3, max_value=100.0)),
)
def test_to_dict_round_trips(fps: int, dims: list[str], dtype: str, gap: float | None) -> None:
    d: dict[str, object] = {
        "fps": fps,
        "features": {"f": {"dtype": dtype, **{n: {"topic": f"/{n}", "field": "v"} for n in dims}}},
    }
    if gap is not None:
        d["episode_gap_s"] = gap
    m = Mapping.from_dict(d)
    assert m.features["f"].names == dims  # file order kept
    assert Mapping.from_dict(m.to_dict()) == m


def test_dotted_dimension_names_like_the_knee_action_names(tmp_path: Path) -> None:
    from replay.systems.knee_fsm.problem import ACTION_NAMES

    dims = "\n".join(
        f'"{n}" = {{ topic = "/impedance", field = "data[{i}]", interp = "hold" }}'
        for i, n in enumerate(ACTION_NAMES)
    )
    m = Mapping.load(write(tmp_path, f"fps = 100\n[features.action]\n{dims}\n"))
    assert m.features["action"].names == list(ACTION_NAMES)


def test_every_recipe_in_datasets_is_a_valid_mapping() -> None:
    recipes = sorted((Path(__file__).resolve().parents[2] / "datasets").glob("*/mapping.toml"))
    assert recipes, "no recipes found in datasets/"
    for path in recipes:
        m = Mapping.load(path)  # raises MappingError naming the recipe and key on any problem
        assert m.fps > 0 and m.features

"""Mapping mistakes a new user makes when writing TOML from ``gait inspect`` output: one clear
line per problem, naming the file and key path and saying what to write."""

from __future__ import annotations

import tomllib

import pytest

from gaitdata.errors import MappingError
from gaitdata.mapping import Mapping, key_path


def _problems(text: str) -> list[str]:
    with pytest.raises(MappingError) as info:
        Mapping.from_dict(tomllib.loads(text), source="m.toml")
    return info.value.problems


def test_unquoted_dotted_feature_name_is_one_line_saying_quote_it() -> None:
    problems = _problems(
        "fps = 100\n[features.observation.state]\n"
        'knee = { topic = "/js", field = "position", key = "knee" }\n'
        'fz = { topic = "/lc", field = "wrench.force.z" }\n'
    )
    assert problems == [
        "m.toml: features.observation.state: holds a table of dimensions, not one dimension: a "
        'feature name with a dot must be quoted, write [features."observation.state"]'
    ]


def test_a_dimension_written_as_its_own_table_still_works() -> None:
    m = Mapping.from_dict(tomllib.loads(
        'fps = 100\n[features."observation.state".fz]\ntopic = "/lc"\nfield = "wrench.force.z"\n'
    ))
    assert m.features["observation.state"].names == ["fz"]


def test_near_miss_keys_suggest_the_right_one() -> None:
    problems = _problems(
        "fps = 100\n[features.x]\n"
        'knee = { topic = "/js", feild = "position", units = "rad" }\n'
        '[event]\nhs = { topic = "/fsm", field = "hs" }\n'
    )
    assert "m.toml: event: unknown key (did you mean \"events\"?); expected one of fps, task, " \
        "robot_type, clock, episode_gap_s, features, time, events, fsm, episode, license, " \
        "source_license" in problems
    assert any(p.startswith('m.toml: features.x.knee.feild: unknown key (did you mean "field"?)')
               for p in problems)
    assert any(p.startswith('m.toml: features.x.knee.units: unknown key (did you mean "unit"?)')
               for p in problems)
    assert "m.toml: features.x.knee.field: missing; the field path inside the message, e.g. " \
        "wrench.force.z" in problems
    assert len(problems) == 4


def test_far_off_keys_get_no_suggestion() -> None:
    (line,) = _problems('fps = 100\nzebra = 1\n[features.x]\na = { topic = "", field = "a" }\n')
    assert line == ("m.toml: zebra: unknown key; expected one of fps, task, robot_type, clock, "
                    "episode_gap_s, features, time, events, fsm, episode, license, "
                    "source_license")


@pytest.mark.parametrize(("field", "unit"), [("t_ms", "ms"), ("time_us", "us"), ("T_NS", "ns")])
def test_time_field_named_in_a_unit_needs_that_unit(field: str, unit: str) -> None:
    (line,) = _problems(
        f'fps = 100\n[time]\ntopic = "log"\nfield = "{field}"\n'
        '[features.x]\na = { topic = "log", field = "a" }\n'
    )
    assert line.startswith(f'm.toml: time.unit: missing, and the time field "{field}" is named '
                           f'in {unit}: add unit = "{unit}"')


def test_time_field_named_in_seconds_or_unnamed_keeps_the_default() -> None:
    for field in ("t_s", "time", "t"):
        m = Mapping.from_dict(tomllib.loads(
            f'fps = 100\n[time]\nfield = "{field}"\n[features.x]\na = {{ topic = "", '
            'field = "a" }\n'))
        assert m.time is not None and m.time.unit == "s"
    m = Mapping.from_dict(tomllib.loads(
        'fps = 100\n[time]\nfield = "t_ms"\nunit = "s"\n[features.x]\na = { topic = "", '
        'field = "a" }\n'))
    assert m.time is not None and m.time.unit == "s"  # stated explicitly: the user's call


def test_key_path_quotes_dotted_parts() -> None:
    assert key_path("features", "observation.state", "knee") == 'features."observation.state".knee'
    assert key_path("events", "heel_strike") == "events.heel_strike"

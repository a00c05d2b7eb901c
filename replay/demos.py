"""The demo registry: ``gait demo [SYSTEM]`` runs one system's whole loop on an embedded default.

``register_demo(name, run, description=…, paper=…)`` with
``run(out: Path, *, seed: int, quick: bool, options: dict, log: Callable[[str], None]) -> int``
(the exit status: 0 every gate passed, 1 one failed). ``options`` come from ``--set key=value``;
a demo refuses keys it does not know. ``gait demo`` without a system runs :data:`DEFAULT_DEMO`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitdata.errors import ConfigError

__all__ = ["DEFAULT_DEMO", "DemoInfo", "get_demo", "register_demo", "registered_demos"]

DemoRun = Callable[..., int]

DEFAULT_DEMO = "knee-fsm"
"""The system ``gait demo`` runs when none is named."""


@dataclass(frozen=True)
class DemoInfo:
    name: str
    run: DemoRun
    description: str
    paper: str | None = None


_DEMOS: dict[str, DemoInfo] = {}


def register_demo(
    name: str, run: DemoRun, *, description: str, paper: str | None = None, replace: bool = False
) -> DemoInfo:
    """Register a demo; ConfigError when the name is taken (unless ``replace``)."""
    if name in _DEMOS and not replace:
        raise ConfigError(f"register_demo: a demo named {name!r} is registered already")
    if not callable(run) or not description:
        raise ConfigError(f"register_demo: {name!r} needs a callable run and a description")
    info = DemoInfo(name, run, description.strip(), paper)
    _DEMOS[name] = info
    return info


def registered_demos() -> list[DemoInfo]:
    return list(_DEMOS.values())


def get_demo(name: str | None) -> DemoInfo:
    """The demo ``name`` (``None``: the default); ConfigError listing the known ones."""
    key = DEFAULT_DEMO if name is None else name
    if key not in _DEMOS:
        raise ConfigError(f"gait demo: unknown system {key!r}; expected one of {', '.join(_DEMOS)}")
    return _DEMOS[key]


def _knee(out: Path, **kw: Any) -> int:
    from replay.systems.knee_fsm.demo import knee_demo

    return knee_demo(out, **kw)


register_demo(
    "knee-fsm",
    _knee,
    description="knee prosthesis: simulate 4 sessions -> MCAP bag -> dataset -> tuples -> "
    "quadratic policy iteration -> closed-loop validation",
    paper="offline-policy-iteration-knee-prosthesis.txt",
)


def _ankle(out: Path, **kw: Any) -> int:
    from replay.systems.ankle_aan.demo import ankle_demo

    return ankle_demo(out, **kw)


register_demo(
    "ankle-aan",
    _ankle,
    description="ankle orthosis: fresh ADHDP -> B, T1-T3, P for 8 simulated subjects + control "
    "group (online learning) -> report (Fig. 3, Fig. 4) -> offline pre-training from the strides",
    paper="rl-aan-gait-training-adhdp.txt",
)


def _hip_lift(out: Path, **kw: Any) -> int:
    from replay.systems.hip_lift.demo import hip_lift_demo

    return hip_lift_demo(out, **kw)


register_demo(
    "hip-lift",
    _hip_lift,
    description="therapist-taught hip-lift robot for foot drop: 5 demonstrations -> MCAP bag -> "
    "dataset -> 5,000-sample cycles -> GMR (9 components) -> the robot imitates -> Table I, "
    "Fig. 4, Fig. 5",
    paper="therapist-taught-gmm-gmr-foot-drop.txt",
)


def _il_vs_rl(out: Path, **kw: Any) -> int:
    from replay.systems.transtibial.demo import il_vs_rl_demo

    return il_vs_rl_demo(out, **kw)


register_demo(
    "il-vs-rl",
    _il_vs_rl,
    description="transtibial ankle in a MuJoCo walker: expert demonstrations -> behaviour "
    "cloning vs PPO for 3 observation sets x 2 limb conditions -> comparison.json, Figs. 6-8",
    paper="il-vs-rl-transtibial-prosthesis-mujoco.txt",
)

"""``gait bo init|suggest|observe|status``: a live Bayesian-optimisation session, trial by trial."""

from __future__ import annotations

import argparse
import contextlib
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

HELP = "a live Bayesian-optimisation session for a therapist running trials one at a time"
DESCRIPTION = """\
Tune a training parameter trial by trial (papers/bayesian-optimization-aan-upper-limb.txt: the
force-field stiffness lambda in [0.1, 1.0], 6 quasi-random trials then 15 chosen by a Gaussian
process and probability of improvement). The session is a folder; its state.json is rewritten
atomically after every observation, so killing the program at any moment loses no trial.

  gait bo init SESSION --bounds 0.1 1.0 [--maximize] [--config bo.toml]
  gait bo suggest SESSION                    # prints the value(s) to try as the last token(s)
  gait bo observe SESSION --x 0.4 --y 1.23   # record a trial's outcome
  gait bo status SESSION [--json]            # trials, recommendation, SESSION/posterior.png

--bounds LOW HIGH once per parameter. By default the outcome is minimised; --maximize for an
outcome to maximise (the paper's J = EG - beta*TE). The --config TOML holds the optimiser's
parameters, e.g.

  optimizer = "bo"          # or "greedy" (the paper's +-0.1 baseline, eq. 21) or "random"
  n_initial = 6
  acquisition = "pi"        # "pi" (eq. 18-19), "ei" or "lcb"
  xi = 0.0                  # PI/EI margin, outcome unit
  incumbent = "observed"    # or "posterior_mean"
  seed = 0

Bad input (x outside the bounds, a non-finite y, a damaged state file): exit 2 and the session is
left as it was.
"""

STATE = "state.json"
PLOT = "posterior.png"
NEXT = "next.json"
"""The next suggestion, computed when the session's state was last written (``init``,
``observe``; a ``suggest`` that had to compute it writes it too). ``ask`` is a pure function of
the configuration and the trials (learners/optimize.py), so the value stored under the SHA-256 of
the exact ``state.json`` bytes (and the toolkit version) is the value ``ask`` returns for that
state: ``suggest`` prints it without importing numpy or fitting the GP (issue 31: start-up within
0.25 s). A missing, damaged or stale file (its hash differs) is ignored and the suggestion is
computed as before."""
NEXT_FORMAT = "gaitdata.bo-next"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="bo_command", metavar="ACTION", required=True)
    init = sub.add_parser("init", help="start a session", description="Start a session folder.")
    init.add_argument("session", metavar="SESSION", type=Path, help="session folder to create")
    init.add_argument("--bounds", nargs=2, type=float, action="append", required=True,
                      metavar=("LOW", "HIGH"), help="parameter range, SI (once per parameter)")
    init.add_argument("--maximize", action="store_true", help="maximise the outcome")
    init.add_argument("--config", type=Path, default=None, help="TOML file of optimiser settings")
    sug = sub.add_parser("suggest", help="the parameter value(s) to try next",
                         description="Print the value(s) to try next (last token(s) of output).")
    sug.add_argument("session", metavar="SESSION", type=Path)
    obs = sub.add_parser("observe", help="record a trial's outcome",
                         description="Record the outcome y of a trial run at x.")
    obs.add_argument("session", metavar="SESSION", type=Path)
    obs.add_argument("--x", nargs="+", type=float, required=True, metavar="X",
                     help="the parameter value(s) the trial used")
    obs.add_argument("--y", type=float, required=True, metavar="Y", help="the trial's outcome")
    st = sub.add_parser("status", help="trials so far, recommendation, posterior plot",
                        description="Trials so far, the recommendation and the GP posterior plot "
                        "(SESSION/posterior.png, one parameter).")
    st.add_argument("session", metavar="SESSION", type=Path)
    st.add_argument("--json", action="store_true", help="print JSON (has a `trials` list)")
    st.add_argument("--no-plot", action="store_true", help="do not write posterior.png")


def _read_config(path: Path | None) -> dict[str, Any]:
    from gaitdata.errors import ConfigError

    if path is None:
        return {}
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the config file ({err.strerror})") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from err


@contextlib.contextmanager
def _locked(session: Path) -> Iterator[None]:
    """An exclusive lock on the session (two `observe` at once must not lose one)."""
    import fcntl

    with open(session / ".lock", "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _load(session: Path) -> Any:
    from gaitdata.errors import ConfigError
    from learners import load_optimizer

    if not (session / STATE).is_file():
        raise ConfigError(
            f"{session}: not a gait bo session (no {STATE}); start one with "
            f"`gait bo init {session} --bounds LOW HIGH`"
        )
    return load_optimizer(session / STATE)


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def _init(args: argparse.Namespace) -> int:
    from gaitdata.errors import ConfigError
    from learners import OPTIMIZERS

    session: Path = args.session
    if (session / STATE).exists():
        raise ConfigError(
            f"{session}: a session already exists ({session / STATE}); choose another folder "
            "or continue it with `gait bo suggest`"
        )
    if session.exists() and (not session.is_dir() or any(session.iterdir())):
        raise ConfigError(f"{session}: exists and is not an empty folder; choose another SESSION")
    config = _read_config(args.config)
    name = str(config.pop("optimizer", "bo"))
    if name not in OPTIMIZERS:
        raise ConfigError(
            f"{args.config}: optimizer must be one of {', '.join(sorted(OPTIMIZERS))}, got {name!r}"
        )
    for key in ("bounds", "maximize"):
        if key in config:
            raise ConfigError(f"{args.config}: {key!r} is given on the command line, not in the "
                              "config file")
    try:
        opt = OPTIMIZERS[name](bounds=args.bounds, maximize=args.maximize, **config)
    except TypeError as err:
        raise ConfigError(f"{args.config}: {err}") from err
    session.mkdir(parents=True, exist_ok=True)
    opt.save(session / STATE)
    _write_next(session, opt)
    ranges = ", ".join(f"[{_fmt(lo)}, {_fmt(hi)}]" for lo, hi in opt.bounds)
    goal = "maximise" if opt.maximize else "minimise"
    print(f"started {session} ({type(opt).__name__}, {goal} the outcome over {ranges}); "
          f"next: gait bo suggest {session}")
    return 0


def _state_key(state_bytes: bytes) -> str:
    import hashlib

    from gaitdata.util import VERSION

    return f"{VERSION}:sha256:{hashlib.sha256(state_bytes).hexdigest()}"


def _next_doc(opt: Any) -> dict[str, Any]:
    """What ``suggest`` prints for ``opt``: ``{"n_trials", "phase", "x"}`` (x: floats)."""
    x = opt.ask()
    phase = (
        "initial design" if opt.n_trials < getattr(opt, "n_initial", 0)
        else type(opt).__name__
    )
    return {"n_trials": int(opt.n_trials), "phase": phase, "x": [float(v) for v in x]}


def _suggest_line(doc: dict[str, Any]) -> str:
    values = " ".join(_fmt(float(v)) for v in doc["x"])
    return f"trial {doc['n_trials'] + 1} ({doc['phase']}): try x = {values}"


def _write_next(session: Path, opt: Any, doc: dict[str, Any] | None = None) -> None:
    """Store ``opt``'s next suggestion (``doc``, default ``_next_doc(opt)``) in
    SESSION/next.json, keyed by state.json's bytes (which ``opt`` was just saved to or loaded
    from). Best effort: a session that cannot be written (read-only) has no stored suggestion."""
    import json

    from gaitdata.util import atomic_write

    try:
        key = _state_key((session / STATE).read_bytes())
    except OSError:
        return
    out = {"format": NEXT_FORMAT, "state": key, **(doc if doc is not None else _next_doc(opt))}
    text = json.dumps(out, allow_nan=False) + "\n"
    with contextlib.suppress(OSError):
        atomic_write(session / NEXT, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _stored_next(session: Path) -> dict[str, Any] | None:
    """The suggestion in SESSION/next.json if it belongs to the current state.json, else None."""
    import json
    import math

    try:
        key = _state_key((session / STATE).read_bytes())
        doc = json.loads((session / NEXT).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    ok = (
        isinstance(doc, dict) and doc.get("format") == NEXT_FORMAT and doc.get("state") == key
        and isinstance(doc.get("n_trials"), int) and isinstance(doc.get("phase"), str)
        and isinstance(doc.get("x"), list) and len(doc["x"]) > 0
        and all(isinstance(v, float) and math.isfinite(v) for v in doc["x"])
    )
    return doc if ok else None


def _suggest(args: argparse.Namespace) -> int:
    session: Path = args.session
    doc = _stored_next(session)
    if doc is None:
        opt = _load(session)
        doc = _next_doc(opt)
        _write_next(session, opt, doc)
    print(_suggest_line(doc))
    return 0


def _observe(args: argparse.Namespace) -> int:
    session: Path = args.session
    _load(session)  # a clear error before taking the lock on a non-session
    with _locked(session):
        opt = _load(session)
        opt.tell(args.x, args.y)
        opt.save(session / STATE)
        _write_next(session, opt)
    print(f"trial {opt.n_trials} recorded: x = {' '.join(_fmt(v) for v in args.x)}, "
          f"y = {_fmt(args.y)}")
    return 0


def _status_doc(opt: Any, session: Path) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "session": str(session),
        "optimizer": type(opt).__name__,
        "config": opt.config_json(),
        "maximize": bool(opt.maximize),
        "n_trials": opt.n_trials,
        "trials": [
            {"trial": k + 1, "x": [float(v) for v in x], "y": float(y)}
            for k, (x, y) in enumerate(zip(opt.X, opt.y, strict=True))
        ],
        "next": [float(v) for v in opt.ask()],
        "recommended": None,
        "best_observed": None,
        "gp": None,
    }
    if opt.n_trials:
        doc["recommended"] = [float(v) for v in opt.recommend()]
        best = int((-opt.y if opt.maximize else opt.y).argmin())
        doc["best_observed"] = {"trial": best + 1, "x": [float(v) for v in opt.X[best]],
                                "y": float(opt.y[best])}
    if hasattr(opt, "model") and opt.n_trials >= 2:
        doc["gp"] = opt.model().hyperparameters()
    return doc


def _status(args: argparse.Namespace) -> int:
    from gaitdata.commands.common import print_json

    session: Path = args.session
    opt = _load(session)
    doc = _status_doc(opt, session)
    doc["plot"] = None
    if not args.no_plot and opt.dim == 1 and hasattr(opt, "model") and opt.n_trials >= 2:
        from gaitdata.util import atomic_write
        from learners.bo import posterior_panel
        from learners.plots import posterior_plot

        panel = posterior_panel(opt, title=f"{session.name}: {opt.n_trials} trials")
        atomic_write(session / PLOT, lambda tmp: posterior_plot(
            [panel], tmp, x_label="x", y_label="outcome"), suffix=".png")
        doc["plot"] = str(session / PLOT)
    if args.json:
        print_json(doc)
        return 0
    goal = "maximised" if opt.maximize else "minimised"
    print(f"{session}: {type(opt).__name__}, outcome {goal}, {opt.n_trials} trial(s)")
    for t in doc["trials"]:
        print(f"  {t['trial']:>3}  x = {' '.join(_fmt(v) for v in t['x']):<12} y = {_fmt(t['y'])}")
    if doc["best_observed"] is not None:
        b = doc["best_observed"]
        print(f"best observed: trial {b['trial']}, x = {' '.join(_fmt(v) for v in b['x'])}, "
              f"y = {_fmt(b['y'])}")
        print(f"recommended (model): x = {' '.join(_fmt(v) for v in doc['recommended'])}")
    if doc["gp"] is not None:
        g = doc["gp"]
        print(f"GP: signal std {_fmt(g['signal_std'])}, length scale "
              f"{' '.join(_fmt(v) for v in g['length_scale'])}, noise std {_fmt(g['noise_std'])}")
    if doc["plot"]:
        print(f"posterior plot: {doc['plot']}")
    print(f"next: x = {' '.join(_fmt(v) for v in doc['next'])}")
    sys.stdout.flush()
    return 0


def run(args: argparse.Namespace) -> int:
    actions = {"init": _init, "suggest": _suggest, "observe": _observe, "status": _status}
    return actions[args.bo_command](args)

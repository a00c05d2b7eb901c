"""Benchmark: wall time of short `gait` commands as whole processes, against a bare interpreter.

Each command runs as a new process (what a user or a script looping over files pays): ``gait
--help``, ``gait info`` on a small dataset (the example dataset: 3 episodes, ~6 s each at 100 Hz),
``gait inspect`` on an 11 kB ROS 1 bag of ../shared/data (segbot_arm__grab_2015.bag), ``gait bo
suggest`` on a session with 8 observations (the Gaussian-process step). The baseline is ``python -c
pass`` of the same interpreter. Runs are interleaved (baseline, command, baseline, command, ...);
the table shows medians of ``--repeats`` runs and the difference to the baseline against the budget
of 0.25 s (issue 31). ``--before DIR``: also run the same commands with DIR/.venv (another
checkout, e.g. the main branch) in the same interleaving, and print the ratio before / now of the
differences.

    .venv/bin/python bench/bench_startup.py [--repeats 9] [--before /work/main]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BUDGET_S = 0.25
REPO = Path(__file__).resolve().parents[1]


def _shared_data() -> Path:
    env = os.environ.get("GAITDATA_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def _gait(venv_python: Path) -> list[str]:
    return [str(venv_python), "-c", "import sys; from gaitdata.cli import main; "
            "sys.exit(main())"]


def _setup(tmp: Path, python: Path) -> dict[str, list[str]]:
    """Inputs in ``tmp`` and the argument lists of the commands (after ``gait``)."""
    ds = tmp / "ds"
    subprocess.run([str(python), "-c", "import sys; from gaitdata.lerobot import "
                    "write_example_dataset; write_example_dataset(sys.argv[1])", str(ds)],
                   check=True)
    session = tmp / "bo"
    gait = _gait(python)
    subprocess.run([*gait, "bo", "init", str(session), "--bounds", "0.1", "1.0"], check=True,
                   capture_output=True)
    for i in range(8):
        x = 0.1 + 0.11 * i
        subprocess.run([*gait, "bo", "observe", str(session), "--x", f"{x:.3f}", "--y",
                        f"{(x - 0.55) ** 2:.5f}"], check=True, capture_output=True)
    bag = _shared_data() / "bags" / "segbot_arm__grab_2015.bag"
    return {
        "gait --help": ["--help"],
        "gait info": ["info", str(ds)],
        "gait inspect": ["inspect", str(bag)],
        "gait bo suggest": ["bo", "suggest", str(session)],
    }


def _run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr.decode()[-400:]}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--before", type=Path, default=None,
                    help="another checkout whose .venv runs the same commands (e.g. /work/main)")
    args = ap.parse_args()
    now = Path(sys.executable)
    pythons = {"now": now}
    if args.before is not None:
        pythons["before"] = args.before / ".venv" / "bin" / "python"
    with tempfile.TemporaryDirectory() as d:
        cmds = _setup(Path(d), now)
        base: list[float] = []
        times: dict[tuple[str, str], list[float]] = {}
        for _ in range(args.repeats):
            for label, argv in cmds.items():
                for which, py in pythons.items():
                    base.append(_run([str(now), "-c", "pass"]))
                    times.setdefault((which, label), []).append(_run([*_gait(py), *argv]))
        b = statistics.median(base)
    print(f"python -c pass: {b * 1000:.0f} ms (median of {len(base)})")
    head = f"{'command':<18}{'now ms':>8}{'now - pass':>12}{'budget':>8}"
    if "before" in pythons:
        head += f"{'before ms':>11}{'before - pass':>15}{'ratio':>7}"
    print(head)
    for label in cmds:
        t = statistics.median(times[("now", label)])
        line = f"{label:<18}{t * 1000:>8.0f}{(t - b) * 1000:>10.0f}ms"
        line += f"{'ok' if t - b <= BUDGET_S else 'OVER':>8}"
        if "before" in pythons:
            tb = statistics.median(times[("before", label)])
            line += f"{tb * 1000:>11.0f}{(tb - b) * 1000:>13.0f}ms{(tb - b) / (t - b):>6.1f}×"
        print(line, flush=True)


if __name__ == "__main__":
    main()

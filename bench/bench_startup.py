"""Benchmark: wall time of short `gait` commands as whole processes, against a bare interpreter.

Each command runs as a new process (what a user or a script looping over files pays): ``gait
--help``, ``gait info`` on a small dataset (the example dataset: 3 episodes, ~6 s each at 100 Hz;
also with ``--no-cycles``, the metadata alone: the default gait-cycle count reads the data
through ``gaitdata.gait``: numpy and pyarrow since issue 31),
``gait inspect`` on an 11 kB ROS 1 bag of ../shared/data (segbot_arm__grab_2015.bag), ``gait bo
suggest`` on a session with 8 observations (the Gaussian-process step; ``observe`` stores the
suggestion in the session, so ``suggest`` reads it); and two floors, the third-party
imports these commands cannot avoid (:data:`FLOORS`). The baseline is ``python -c
pass`` of the same interpreter. Runs are interleaved (baseline, command, baseline, command, ...);
the table shows medians of ``--repeats`` runs (wall time and the child's CPU time) and the
difference to the baseline against the budget of 0.25 s (issue 31). ``--before DIR``: also run the
same commands with DIR/.venv (another checkout, e.g. the main branch) in the same interleaving, and
print the ratio before / now of the differences.

Bytecode: the children write and read compiled modules in a cache folder of their own
(``PYTHONPYCACHEPREFIX`` in the temporary folder, ``PYTHONDONTWRITEBYTECODE`` removed), filled by
one untimed run of every command (and of ``python -c pass``) per interpreter: what an installed
toolkit pays. ``--no-bytecode-cache`` keeps the environment as it is (with
``PYTHONDONTWRITEBYTECODE=1``, as on the shared machine, every run compiles the project's modules
from source).

``--same-as DIR``: instead of timing, run every command the start-up work touches with this
checkout and with DIR (e.g. a checkout of main at the branch point) and compare stdout, stderr and
exit status byte for byte (:func:`output_commands`: ``gait info`` on 7 datasets × 3 option sets
plus a missing and a damaged dataset, ``gait inspect`` on every recording of ../shared/data/bags
as text and ``--json`` and on those of ../shared/data/gait, the help of ``gait``, ``gait info``
and ``gait inspect`` and four argument errors); exit 1 when one differs.

    .venv/bin/python bench/bench_startup.py [--repeats 9] [--before /work/main]
        [--no-bytecode-cache]
    .venv/bin/python bench/bench_startup.py --same-as /work/main
"""

from __future__ import annotations

import argparse
import os
import resource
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
        "gait info --no-cycles": ["info", str(ds), "--no-cycles"],
        "gait inspect": ["inspect", str(bag)],
        "gait bo suggest": ["bo", "suggest", str(session)],
        **FLOORS,
    }


FLOORS = {
    "floor: numpy+pyarrow.pq": ["-c", "import numpy, pyarrow.parquet"],
    "floor: numpy+rosbag1": ["-c", "import numpy, rosbags.rosbag1, rosbags.typesys"],
}
"""Third-party imports the commands cannot do without (`gait info` reads parquet; `gait inspect`
of a ROS 1 bag decompresses chunks with rosbags' reader and parses definitions with its type
system): the rows show what is left of the budget for the toolkit itself."""


def _argv(py: Path, args: list[str]) -> list[str]:
    """The command line: ``gait ARGS`` with interpreter ``py``, or ``py ARGS`` for a floor row."""
    return [str(py), *args] if args[:1] == ["-c"] else [*_gait(py), *args]


def _env(pycache: Path | None) -> dict[str, str]:
    """The children's environment: a bytecode cache in ``pycache`` (``None``: as it is)."""
    env = dict(os.environ)
    if pycache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    return env


def _run(cmd: list[str], cwd: Path | None = None,
         env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall s, CPU s = user + system of the child) of one run, in folder ``cwd``."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, cwd=cwd, env=env)
    dt = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr.decode()[-400:]}")
    return dt, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def output_commands(tmp: Path) -> list[list[str]]:
    """The argument lists (after ``gait``) whose outputs must not change: ``gait info`` on the
    datasets of ``tests/gaitdata/test_startup_paths.py`` (both sides, standing, logged events,
    sparse logged events, none) and the example with and without a dataset card, as text, ``--json``
    and ``--no-cycles``; ``gait info`` of a folder that is not a dataset and of one whose episode
    uses a task it does not list; ``gait inspect`` of every recording of ../shared/data; help
    texts and argument errors (bare ``gait``, a missing or unknown option, an unknown command)."""
    sys.path.insert(0, str(REPO))
    from gaitdata.lerobot import write_example_dataset
    from tests.gaitdata import test_startup_paths as t

    roots = {
        "ex": write_example_dataset(tmp / "ex").root,
        "standing": t._two_sided(tmp / "standing"),
        "both": t._logged_both_sides(tmp / "both"),
        "logged": t._logged(tmp / "logged", False),
        "sparse": t._logged(tmp / "sparse", True),
        "xy": t._no_events(tmp / "xy"),
    }
    bad = write_example_dataset(tmp / "bad").root  # episode 0 says task 0 only: give it task 1
    _retask(bad)
    cmds = [["info", str(r), *opt] for r in (*roots.values(), bad)
            for opt in ([], ["--json"], ["--no-cycles"])]
    cmds.append(["info", str(tmp / "missing")])
    cmds += [["--help"], ["info", "--help"], ["inspect", "--help"], ["info"],
             ["info", "--bogus", str(roots["ex"])], ["nope"], []]
    data = _shared_data()
    for f in sorted((data / "bags").iterdir()):
        cmds += [["inspect", str(f)], ["inspect", str(f), "--json"]]
    cmds += [["inspect", str(f)] for f in sorted((data / "gait").iterdir())]
    return cmds


def _retask(root: Path) -> None:
    """Add a task to ``root``'s task table and use it in episode 0's data rows (its episodes row
    keeps the old task): ``gait info`` reports the mismatch."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tasks_path = root / "meta" / "tasks.parquet"
    tasks = pq.read_table(tasks_path)
    extra = pa.table({name: [("another task" if name == "task" else tasks.num_rows)]
                      for name in tasks.column_names}, schema=tasks.schema)
    pq.write_table(pa.concat_tables([tasks, extra]), tasks_path)
    for f in sorted((root / "data").rglob("*.parquet"))[:1]:
        table = pq.read_table(f)
        ti = table.column("task_index").to_pylist()
        ep = table.column("episode_index").to_pylist()
        new = pa.array([tasks.num_rows if e == ep[0] and i % 2 else v
                        for i, (v, e) in enumerate(zip(ti, ep, strict=True))],
                       type=table.schema.field("task_index").type)
        pq.write_table(table.set_column(table.schema.get_field_index("task_index"),
                                        "task_index", new), f)


def same_outputs(other: Path) -> int:
    """Run :func:`output_commands` with this checkout and ``other``; 0 when all are equal."""
    pythons = {"now": Path(sys.executable), "other": other / ".venv" / "bin" / "python"}
    same = differ = 0
    with tempfile.TemporaryDirectory() as d:
        for argv in output_commands(Path(d)):
            out = {}
            for which, py in pythons.items():
                p = subprocess.run(_argv(py, argv), capture_output=True, cwd=py.parents[2])
                out[which] = (p.returncode, p.stdout, p.stderr)
            if out["now"] == out["other"]:
                same += 1
            else:
                differ += 1
                print(f"DIFFERS: gait {' '.join(argv)}", flush=True)
                for which, (rc, so, se) in out.items():
                    print(f"  {which}: exit {rc}; stdout {so[-300:]!r}; stderr {se[-300:]!r}")
    print(f"{same} of {same + differ} outputs equal (stdout, stderr, exit status), "
          f"{Path.cwd()} vs {other}")
    return 1 if differ else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--before", type=Path, default=None,
                    help="another checkout whose .venv runs the same commands (e.g. /work/main)")
    ap.add_argument("--no-bytecode-cache", action="store_true",
                    help="run the children in this environment as it is (no bytecode cache)")
    ap.add_argument("--same-as", type=Path, default=None,
                    help="compare the outputs of the commands with those of this checkout")
    args = ap.parse_args()
    if args.same_as is not None:
        raise SystemExit(same_outputs(args.same_as))
    now = Path(sys.executable)
    pythons = {"now": now}
    if args.before is not None:
        pythons["before"] = args.before / ".venv" / "bin" / "python"
    with tempfile.TemporaryDirectory() as d:
        cmds = _setup(Path(d), now)
        envs = {which: _env(None if args.no_bytecode_cache else Path(d) / f"pyc-{which}")
                for which in pythons}
        base_env = _env(None if args.no_bytecode_cache else Path(d) / "pyc-pass")
        _run([str(now), "-c", "pass"], env=base_env)  # fills the bytecode caches, untimed
        for which, py in pythons.items():
            for argv in cmds.values():
                _run(_argv(py, argv), cwd=py.parents[2], env=envs[which])
        base: list[tuple[float, float]] = []
        times: dict[tuple[str, str], list[tuple[float, float]]] = {}
        paired: dict[tuple[str, str], list[float]] = {}  # CPU of a run minus its baseline's
        for _ in range(args.repeats):
            for label, argv in cmds.items():
                for which, py in pythons.items():
                    base.append(_run([str(now), "-c", "pass"], env=base_env))
                    # in the checkout of that interpreter: `python -c` puts the current folder
                    # first on sys.path, so from another folder it would import that folder's code
                    run = _run(_argv(py, argv), cwd=py.parents[2], env=envs[which])
                    times.setdefault((which, label), []).append(run)
                    paired.setdefault((which, label), []).append(run[1] - base[-1][1])

    def med(runs: list[tuple[float, float]], i: int) -> float:
        return statistics.median(r[i] for r in runs)

    bw, bc = med(base, 0), med(base, 1)
    print(f"python -c pass: {bw * 1000:.0f} ms wall, {bc * 1000:.0f} ms CPU (median of "
          f"{len(base)}); load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          + ("no bytecode cache (the environment as it is)" if args.no_bytecode_cache
             else "bytecode cached"))
    print("differences to python -c pass, ms (wall: what a user waits on this machine now; CPU:"
          " user + system, the same on an idle core)")
    head = f"{'command':<24}{'wall':>7}{'CPU':>7}{'budget wall':>13}{'budget CPU':>12}"
    if "before" in pythons:
        head += f"{'before wall':>13}{'before CPU':>12}{'CPU ratio':>11}"
    print(head)
    for label in cmds:
        now_w = med(times[("now", label)], 0) - bw
        now_c = med(times[("now", label)], 1) - bc
        line = f"{label:<24}{now_w * 1000:>7.0f}{now_c * 1000:>7.0f}"
        line += f"{'ok' if now_w <= BUDGET_S else 'OVER':>13}"
        line += f"{'ok' if now_c <= BUDGET_S else 'OVER':>12}"
        if "before" in pythons:
            bef_w = med(times[("before", label)], 0) - bw
            bef_c = med(times[("before", label)], 1) - bc
            line += f"{bef_w * 1000:>13.0f}{bef_c * 1000:>12.0f}{bef_c / now_c:>10.2f}×"
        print(line, flush=True)
    print("CPU − pass per run (each run minus the baseline run just before it), ms: median "
          "[distribution-free interval of the median, coverage ≥ 95 % where the runs allow]")
    for label in cmds:
        print(f"{label:<24}" + "   ".join(
            f"{which} {_median_interval(paired[(which, label)])}" for which in pythons))


def _median_interval(values: list[float]) -> str:
    """``median [lo, hi]`` in ms: the order statistics (k, n + 1 − k) around the median with the
    largest k whose binomial coverage 1 − 2 P(B(n, ½) < k) is at least 95 % (n ≤ 5: the range)."""
    import math

    v = sorted(values)
    n = len(v)
    k = 1
    while k + 1 <= n // 2 and 1 - 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n >= 0.95:
        k += 1
    cover = 1 - 2 * sum(math.comb(n, i) for i in range(k)) / 2**n
    return (f"{statistics.median(v) * 1000:.0f} [{v[k - 1] * 1000:.0f}, {v[n - k] * 1000:.0f}]"
            f" ({100 * cover:.0f} %)")


if __name__ == "__main__":
    main()

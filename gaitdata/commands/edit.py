"""``gait edit {merge,split,delete,select,rename-task}``: new datasets from existing ones."""

from __future__ import annotations

import argparse
from typing import Any

HELP = "merge, split, delete episodes, select features or rename a task (writes a new dataset)"
DESCRIPTION = """\
Edit LeRobot v3.0 datasets. Every subcommand writes a NEW dataset (--out, which must not exist)
built in a staging folder and renamed into place; inputs are never modified. Indices, timestamps,
task indices, statistics, the episodes table, the dataset card (README.md) and the provenance
(meta/gaitdata.json: the inputs' sources, the edit, each input's former provenance) are recomputed.
Bad input exits 2, one line per problem, with nothing written.

  gait edit merge data/knee-a data/knee-b --out data/knee-ab
  gait edit split data/knee --fraction 0.8 --seed 0 --out data/knee-split   # train/ and test/
  gait edit split data/knee --episodes 0,3 --out parts        # parts/selected, parts/rest
  gait edit split data/knee --by-task --out per-task          # per-task/task-0, task-1 ...
  gait edit split data/knee --where subject=S1 --out s1       # s1/match, s1/rest
  gait edit delete data/knee --episodes 2,5 --out data/knee-clean
  gait edit select data/knee --keep observation.state action --out data/knee-small
  gait edit rename-task data/knee "walk" "level walking" --out data/knee-renamed
"""
ORDER = 25


def _episodes(text: str) -> list[int]:
    """``"0,3,5-7"`` -> [0, 3, 5, 6, 7]."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part[1:]:
                a, b = part.split("-", 1)
                out.extend(range(int(a), int(b) + 1))
            else:
                out.append(int(part))
        except ValueError as err:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a list of episode indices like 0,3,5-7") from err
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="edit_command", metavar="SUBCOMMAND", required=True)
    m = sub.add_parser("merge", help="one dataset from several with the same features and fps")
    m.add_argument("datasets", nargs="+", help="dataset folders, in output episode order")
    s = sub.add_parser("split", help="split by episodes, fraction+seed, task or a predicate")
    s.add_argument("dataset")
    g = s.add_mutually_exclusive_group(required=True)
    g.add_argument("--episodes", type=_episodes, help="episodes for part 'selected', e.g. 0,3,5-7")
    g.add_argument("--fraction", type=float, help="fraction of episodes in part 'train' "
                   "(needs --seed)")
    g.add_argument("--by-task", action="store_true", help="one part per task: task-<index>")
    g.add_argument("--where", help="episode-metadata predicate KEY OP VALUE (= != < <= > >=), "
                   "e.g. subject=S1; keys task and length are also known")
    s.add_argument("--seed", type=int, help="random seed of --fraction")
    d = sub.add_parser("delete", help="drop episodes (the rest renumbered)")
    d.add_argument("dataset")
    d.add_argument("--episodes", type=_episodes, required=True, help="e.g. 2,5 or 0-3")
    se = sub.add_parser("select", help="keep or drop features")
    se.add_argument("dataset")
    g2 = se.add_mutually_exclusive_group(required=True)
    g2.add_argument("--keep", nargs="+", help="features to keep (default columns always kept)")
    g2.add_argument("--drop", nargs="+", help="features to drop")
    r = sub.add_parser("rename-task", help="rename a task (merges with an existing one)")
    r.add_argument("dataset")
    r.add_argument("old")
    r.add_argument("new")
    for sp in (m, s, d, se, r):
        sp.add_argument("--out", required=True, help="output folder (must not exist)")
        sp.add_argument("--json", action="store_true", help="print the result as JSON")


def _describe(ds: Any) -> dict[str, Any]:
    return {"path": str(ds.root), "episodes": ds.num_episodes, "frames": ds.num_frames,
            "tasks": list(ds.tasks)}


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands.common import print_json
    from gaitdata.errors import ConfigError
    from gaitdata.lerobot import edit

    cmd = args.edit_command
    if cmd == "merge":
        results = {"merged": edit.merge_datasets(args.datasets, args.out)}
    elif cmd == "split":
        if args.fraction is None and args.seed is not None:
            raise ConfigError("gait edit split: --seed only goes with --fraction")
        results = edit.split_dataset(args.dataset, args.out, episodes=args.episodes,
                                     fraction=args.fraction, seed=args.seed,
                                     by_task=bool(args.by_task), where=args.where)
    elif cmd == "delete":
        results = {"kept": edit.delete_episodes(args.dataset, args.episodes, args.out)}
    elif cmd == "select":
        results = {"selected": edit.select_features(args.dataset, args.out, keep=args.keep,
                                                    drop=args.drop)}
    else:
        results = {"renamed": edit.rename_task(args.dataset, args.old, args.new, args.out)}
    summary = {name: _describe(ds) for name, ds in results.items()}
    if args.json:
        print_json({"command": cmd, "outputs": summary})
    else:
        for name, s in summary.items():
            print(f"{name:9} {s['path']}  episodes {s['episodes']}  frames {s['frames']}  "
                  f"tasks {len(s['tasks'])}")
    return 0

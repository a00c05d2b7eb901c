"""``gait ingest SRC... --mapping M --out DIR``: recordings -> one LeRobot v3.0 dataset."""

from __future__ import annotations

import argparse

HELP = "turn recordings (bags, MCAP, MATLAB, CSV, C3D) into a LeRobot dataset via a TOML mapping"
DESCRIPTION = """\
Read each recording, take the fields the mapping names, resample them onto the mapping's fps grid
(frames only where every mapped field has data: nothing is extrapolated, held values persist until
they change) and write one LeRobot v3.0 dataset. The mapping and the sources are checked before any
data is written; any error leaves no output folder, and --append never damages the existing
dataset. Use `gait inspect FILE` to see the topics and fields a mapping can name.

example mapping (mapping.toml):

  fps = 100                         # output frame rate, integer Hz (required)
  task = "treadmill walking 1.0 m/s" # default: the first source file's name
  robot_type = "knee_prosthesis"
  clock = "header"                  # "header" stamps where present, else log time | "log"
  episode_gap_s = 0.5               # optional: a longer gap in a mapped topic splits the episode

  [features."observation.state"]    # dimensions in file order become the feature's names
  knee_angle = { topic = "/knee/joint_states", field = "position", key = "knee", unit = "rad" }
  knee_velocity = { topic = "/knee/joint_states", field = "velocity[0]", unit = "rad/s" }
  load_z = { topic = "/load_cell", field = "wrench.force.z", scale = -1.0, unit = "N" }

  [features.action]
  stiffness = { topic = "/impedance", field = "data[0]", interp = "hold" }

  [features."observation.state_fsm"]
  state = { topic = "/fsm", field = "state", dtype = "int64" }

  [events]                          # per-frame bool features events.<name> + exact times
  heel_strike = { topic = "/fsm", field = "heel_strike", kind = "flag" }
  # time events (MATLAB, tables, C3D): what the stored times count from, and a side label:
  # contact = { topic = "", field = "ic_s", time_base = "start", offset_s = 0.0,
  #             split_by = "foot", labels = { L = "heel_strike_left", R = "heel_strike_right" } }
  # time_base: "column" (default; the [time] clock) | "start" (from the first sample) | "unix";
  # unit = "ms" or rate_hz = <Hz> (sample numbers); every event outside every episode: exit 2

  # [episode]                       # the other files of one trial, beside each source
  # files = { plates = "{stem}_forces.csv" }   # then topic = "@plates:" (a table) ...

  [fsm]                             # the controller's own state codes (default STF=0 … SWE=3)
  feature = "observation.state_fsm"
  codes = { 1 = "STF", 2 = "STE", 3 = "SWF", 4 = "SWE", 0 = "none" }

  # non-ROS files (MATLAB, CSV): the file-level time base
  # [time]
  # topic = "ControllerOutputs"
  # field = "time_out"
  # unit = "s"                      # s | ms | us | ns

dimension keys: topic, field, key (the element whose entry in a parallel string list — name,
joint_names — equals it), unit, scale, offset (applied after interpolation: value * scale +
offset), interp (linear | hold | nearest; default linear for floats, hold for int64/bool), dtype
(float32 default | float64 | int64 | bool; or per feature).

field paths: dotted names with [i] indexes (wrench.force.z, data[0]); name[field=value] picks the
array element whose string field equals value, e.g. /tf
"transforms[child_frame_id=base_link].transform.translation.x" (a message without it gives no
sample); points[*].positions expands a trajectory (JointTrajectory, moveit RobotTrajectory) into
one sample per point at the message stamp + its time_from_start. MATLAB tables and timetables are
topics whose columns are fields.

refused (exit 2) rather than written wrong: a source already in the --append dataset (same sha256;
--allow-duplicate adds it again), events that all fall outside the recording, a joint angle
declared rad / deg that turns more than once (degrees declared rad), a [time] unit that puts the
sample rate 10x or more away from fps when another unit fits, a truncated bag without --salvage
(with it: every complete chunk is kept and what was lost is said).

examples:
  gait ingest session_*.mcap --mapping datasets/knee/mapping.toml --out data/knee
  gait ingest day2.bag --mapping m.toml --out data/knee --append --workers 2
  gait ingest /shared/bags/*.mcap --mapping m.toml --out /shared/data/knee --cluster local:2
  gait ingest /shared/bags/*.mcap --mapping m.toml --out /shared/data/knee \
      --cluster tcp://scheduler:8786 --skip-bad

--cluster runs the work on dask.distributed (pip install 'gaitdata[cluster]'): local:N starts a
LocalCluster of N worker processes here, tcp://HOST:PORT uses a running `dask scheduler`. Workers
read, align and write each file's episodes straight into the dataset being built, so the --out
folder must be on a file system every worker mounts at the same path, and the sources must be at
the same paths there (checked before any data is read). The dataset equals a local ingest's
(one data file per source instead of ~100 MB files). --skip-bad leaves out (and lists) a file
that fails to read on a worker instead of failing the ingest; missing files and a mapping that
does not fit a file are still reported, all at once, before anything runs.

exit status: 0 written, 2 bad input (one line per problem; nothing written), 130 interrupted
(Ctrl-C: the cluster's tasks are cancelled, nothing is written)
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sources", nargs="+", metavar="SRC",
                   help="recordings: files or ROS 2 bag folders (one or more)")
    p.add_argument("--mapping", required=True, metavar="M", help="the TOML mapping file")
    p.add_argument("--out", required=True, metavar="DIR", help="the dataset folder to write")
    p.add_argument("--append", action="store_true",
                   help="add episodes to the dataset at DIR (created when absent)")
    p.add_argument("--allow-duplicate", action="store_true",
                   help="add a source whose content (sha256) the dataset already holds, or that "
                   "is given twice (refused by default: its episodes would be there twice)")
    p.add_argument("--msg-dir", metavar="D", default=None,
                   help="folder of custom .msg/.idl message definitions")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="read and align N files in parallel processes (default 1)")
    p.add_argument("--cluster", metavar="SPEC", default=None,
                   help="run on a dask cluster: local:N (a LocalCluster of N workers) or "
                   "tcp://HOST:PORT (a running scheduler); --out must be on a shared file system")
    p.add_argument("--skip-bad", action="store_true",
                   help="with --cluster: leave out (and list) files that are bad input instead of "
                   "failing the ingest")
    p.add_argument("--salvage", action="store_true",
                   help="ingest every complete chunk / committed row of a damaged recording and "
                   "report what was lost")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--profile", action="store_true",
                   help="print where the time went (open, hash, read raw bytes, decode, sort, "
                   "align, write, finalise; in --json under \"profile\")")


def run(args: argparse.Namespace) -> int:
    from gaitdata.commands.common import print_json
    from gaitdata.errors import ConfigError
    from gaitdata.pipeline import ingest_with_summary

    if args.workers < 1:
        raise ConfigError(f"--workers: {args.workers} is not a positive number of processes")
    from pathlib import Path

    out = Path(args.out)
    if out.is_dir() and not args.append:  # said in the command's own words, not the API's
        raise ConfigError(
            f"{out}: already exists; pass --append to add episodes to it, or choose a new "
            "output folder for --out"
        )
    _, summary = ingest_with_summary(
        args.sources,
        mapping=args.mapping,
        out=args.out,
        append=args.append,
        msg_dir=args.msg_dir,
        workers=args.workers,
        salvage=args.salvage,
        progress=not args.no_progress and not args.json,
        profile=args.profile,
        cluster=args.cluster,
        skip_bad=args.skip_bad,
        allow_duplicate=args.allow_duplicate,
    )
    if args.json:
        print_json(summary.to_dict())
    else:
        print("\n".join(summary.lines()))
    return 0

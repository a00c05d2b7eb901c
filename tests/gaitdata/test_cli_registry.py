"""The ``gait`` dispatcher: commands come from the registry (kind ``commands``), in the order of a
user's day, and ``gait --help`` imports no heavy module (numpy, pandas) and no command runs."""

from __future__ import annotations

import argparse
import subprocess
import sys
import types
from typing import Any

import pytest

from gaitdata import registry
from gaitdata.cli import COMMANDS, build_parser, command_names


def test_builtin_commands_are_declared_and_listed_in_day_order() -> None:
    declared = registry.entries("commands")
    assert set(COMMANDS) <= set(declared)
    assert all(declared[n].distribution == "gaitdata" for n in COMMANDS)
    assert command_names()[: len(COMMANDS)] == list(COMMANDS)
    helps = build_parser().format_help()
    positions = [helps.index(f"\n    {name} ") for name in COMMANDS]
    assert positions == sorted(positions)


def test_upper_layer_commands_are_registered_from_their_packages() -> None:
    targets = {n: e.target for n, e in registry.entries("commands").items()}
    assert targets["fit"].startswith("learners.commands.")
    assert targets["bo"].startswith("learners.commands.")
    for name in ("simulate", "replay", "demo"):
        assert targets[name].startswith("replay.commands."), name
    assert all(targets[n].startswith("gaitdata.commands.")
               for n in ("info", "inspect", "ingest", "cycles", "tuples"))


def test_help_imports_nothing_heavy() -> None:
    code = (
        "import sys\n"
        "from gaitdata.cli import main\n"
        "try:\n"
        "    main(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "heavy = [m for m in ('numpy', 'pandas', 'pyarrow', 'torch', 'scipy')\n"
        "         if m in sys.modules]\n"
        "print('HEAVY', heavy)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       check=False)
    assert r.returncode == 0, r.stderr
    assert "HEAVY []" in r.stdout and "demo" in r.stdout


def test_a_command_registered_at_run_time_runs(run_gait: Any) -> None:
    mod = types.ModuleType("hello_command")
    mod.HELP = "say hello (a test's command)"  # type: ignore[attr-defined]
    mod.DESCRIPTION = "Say hello."  # type: ignore[attr-defined]

    def add_arguments(p: argparse.ArgumentParser) -> None:
        p.add_argument("who")

    def run(args: argparse.Namespace) -> int:
        print(f"hello {args.who}")
        return 0

    mod.add_arguments = add_arguments  # type: ignore[attr-defined]
    mod.run = run  # type: ignore[attr-defined]
    registry.register("commands", "hello", obj=mod)
    try:
        assert command_names()[-1] == "hello"
        status, out, _ = run_gait("hello", "world")
        assert status == 0 and out == "hello world\n"
    finally:
        registry.unregister("commands", "hello")
    with pytest.raises(SystemExit):
        run_gait("hello", "world")

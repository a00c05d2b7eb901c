"""Start-up: the CLI shell, the registry scan and the commands' modules import nothing heavy.

Run in a fresh interpreter (this test process has numpy and pandas loaded already); checks which
modules are in ``sys.modules``, not timings (bench/bench_startup.py measures those).
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("numpy", "pandas", "pyarrow", "matplotlib", "scipy", "torch", "sklearn", "rosbags",
         "mcap", "h5py", "ezc3d", "numba", "gymnasium", "mujoco", "cvxpy")


def _loaded_after(code: str) -> list[str]:
    probe = (f"import sys, json\n{code}\n"
             f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True)
    loaded: list[str] = json.loads(out.stdout.strip().splitlines()[-1])
    return loaded


def test_importing_the_cli_imports_no_heavy_module() -> None:
    assert _loaded_after("import gaitdata.cli") == []


def test_gait_help_loads_every_command_module_and_no_heavy_module() -> None:
    code = ("import contextlib, io\nfrom gaitdata import registry\nfrom gaitdata.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as buf:\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
            "assert 'inspect' in buf.getvalue() and 'bo' in buf.getvalue()\n"
            "for kind in registry.KINDS:\n    registry.names(kind)\n"
            "for name in registry.names('commands'):\n    registry.load('commands', name)\n")
    assert _loaded_after(code) == []


def test_the_registry_names_the_declaring_distribution() -> None:
    from gaitdata import registry

    # the scan names the distribution that declared each entry
    for kind, name in (("commands", "info"), ("simulators", "hip-lift"), ("learners", "gmr")):
        assert registry.get(kind, name).distribution == "gaitdata"

"""Subcommands of ``gait``: one module each (see :mod:`gaitdata.cli` for the contract)."""

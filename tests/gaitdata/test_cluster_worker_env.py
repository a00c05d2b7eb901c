"""A ``local:N`` cluster's workers start without dask's ``MALLOC_TRIM_THRESHOLD_=65536`` (which
makes every large numpy array of a read a fresh, zero-filled mapping: ~60 % more CPU per
file, measured) and keep the rest of the nanny's environment."""

from __future__ import annotations

import os

import pytest

from gaitdata.cluster import connect


def _env() -> dict[str, str | None]:
    return {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS")}


def test_local_workers_keep_glibc_trimming_and_the_other_variables(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import dask
    import distributed  # noqa: F401  (loads its configuration defaults)

    assert dask.config.get("distributed.nanny.pre-spawn-environ")["MALLOC_TRIM_THRESHOLD_"]
    # (an earlier default LocalCluster in this process may have put it into os.environ: the
    # nanny sets its pre-spawn variables in the parent before spawning)
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with connect("local:1") as session:
        (env,) = session.client.run(_env).values()
    assert env == {"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "1"}
    # dask's own default is left as it was for clusters the caller builds
    assert dask.config.get("distributed.nanny.pre-spawn-environ")["MALLOC_TRIM_THRESHOLD_"]

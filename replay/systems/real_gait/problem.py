"""The ``real-gait`` problem: an open-loop-only problem (no simulator) — an ankle-moment policy
(N·m/kg) from the same side's hip, knee and ankle angles and velocities, judged on held-out cycles
of real recordings (``gait replay POLICY --dataset HELD_OUT``).

Its gates (:func:`open_loop_gates`, the hook ``real-gait.open_loop_gates`` that
:func:`replay.logged.open_loop_arrays` calls) are on the held-out data, not on a simulation:

- ``prediction_error``: the held-out MAE of the ankle moment at most :data:`MAE_LIMIT_NM_PER_KG`,
  the mean over the stride of the between-person SD of the ankle moment in Winter's
  natural-cadence table (``../shared/data/gait/``'s Winter workbook; a test recomputes it from
  the file): a policy whose error exceeds the spread between healthy
  people tells a device nothing about *this* person.
- ``ankle_moment_range`` (the spec's signal range): every predicted sample within
  −1.0 … 3.0 N·m/kg, wider than Winter's mean ± 3 SD at every 2 % of the stride (−0.68 … 2.39,
  tested against the file); a prediction outside it is not a walking moment.
- ``finite`` (every open-loop replay).

Both limits were fixed before the first validation run.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gaitdata.problems import Dim, ProblemSpec, SignalRange
from replay.gates import GateResult, Violation

__all__ = ["MAE_LIMIT_NM_PER_KG", "REAL_GAIT", "open_loop_gates"]

_DEG = 180.0 / math.pi
MAE_LIMIT_NM_PER_KG = 0.14
"""Mean over the stride of Winter's natural-cadence ankle-moment SD (0.141 N·m/kg), rounded."""

REAL_GAIT = ProblemSpec(
    name="real-gait",
    description="ankle moment (N·m/kg) from the same side's hip, knee, ankle angles and "
    "velocities, open loop on held-out cycles of real gait-lab recordings (no simulator)",
    paper="il-vs-rl-transtibial-prosthesis-mujoco.txt",
    state=(
        Dim("hip_angle_rad", "rad", "°", _DEG, "hip flexion"),
        Dim("knee_angle_rad", "rad", "°", _DEG, "knee flexion"),
        Dim("ankle_angle_rad", "rad", "°", _DEG, "ankle dorsiflexion"),
        Dim("hip_velocity_rad_s", "rad/s", "°/s", _DEG, "hip velocity"),
        Dim("knee_velocity_rad_s", "rad/s", "°/s", _DEG, "knee velocity"),
        Dim("ankle_velocity_rad_s", "rad/s", "°/s", _DEG, "ankle velocity"),
    ),
    action=(Dim("ankle_moment_nm_per_kg", "N·m/kg", label="ankle moment"),),
    action_mode="absolute",
    signal_ranges=(
        SignalRange("ankle_moment_range", "predicted ankle moment", "ankle_moment_nm_per_kg",
                    unit="N·m/kg", low=-1.0, high=3.0),
    ),
)


def open_loop_gates(spec: ProblemSpec, predicted: NDArray[np.float64],
                    logged: NDArray[np.float64], names: list[str]) -> list[GateResult]:
    """``prediction_error`` and the spec's signal ranges on held-out predictions (N, m)."""
    gates: list[GateResult] = []
    j = names.index("ankle_moment_nm_per_kg")
    err = predicted[:, j] - logged[:, j]
    ok = np.isfinite(err)
    mae = float(np.mean(np.abs(err[ok]))) if ok.any() else math.inf
    viol = [] if mae <= MAE_LIMIT_NM_PER_KG else [Violation(
        "prediction_error", -1, -1, names[j], mae, MAE_LIMIT_NM_PER_KG,
        f"held-out MAE of {names[j]} {mae:.3f} N·m/kg above {MAE_LIMIT_NM_PER_KG} N·m/kg "
        "(Winter's mean between-person SD)")]
    gates.append(GateResult(
        "prediction_error", not viol,
        f"held-out MAE of the ankle moment at most {MAE_LIMIT_NM_PER_KG} N·m/kg",
        viol, {"mae_nm_per_kg": mae, "limit_nm_per_kg": MAE_LIMIT_NM_PER_KG}))
    for rng in spec.signal_ranges:
        k = names.index(rng.signal)
        v = predicted[:, k]
        bad = np.flatnonzero(((v < rng.low) if rng.low is not None else False)
                             | ((v > rng.high) if rng.high is not None else False))
        rv = []
        for i in bad[:1000]:
            lim = rng.low if rng.low is not None and v[i] < rng.low else rng.high
            assert lim is not None
            rv.append(Violation(rng.gate, -1, int(i), rng.signal, float(v[i]), float(lim),
                                f"sample {i}: {rng.signal} = {v[i]:.3f} outside "
                                f"{rng.low}…{rng.high} {rng.unit}"))
        gates.append(GateResult(rng.gate, not rv, rng.describe().replace(
            "in every cycle", "in every held-out sample"), rv, {"n_outside": int(bad.size)}))
    return gates

"""Generators of lab-format files with known values: MAT v5 (scipy), MAT v7.3 (h5py, MATLAB's own
layout), CSV/TSV tables, small C3D trials (ezc3d), and a synthetic "prosthesis controller log".

``tests/gaitdata/conftest.py`` puts this folder on ``sys.path``: ``import labfactory as lf``.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Cell",
    "ControllerLog",
    "controller_log",
    "write_c3d",
    "write_csv",
    "write_mat_v5",
    "write_mat_v73",
]

_CLASS = {
    "float64": "double", "float32": "single", "int8": "int8", "uint8": "uint8",
    "int16": "int16", "uint16": "uint16", "int32": "int32", "uint32": "uint32",
    "int64": "int64", "uint64": "uint64", "bool": "logical",
}  # fmt: skip


class Cell(list[Any]):
    """A MATLAB cell array for :func:`write_mat_v73` (a plain list of dicts is a struct array)."""


# ----------------------------------------------------------------------------- MAT v5
def write_mat_v5(path: Path, data: Mapping[str, Any]) -> Path:
    """Nested dicts become structs, 1-D arrays become N×1 columns (scipy ``oned_as="column"``)."""
    import scipy.io as sio

    sio.savemat(str(path), dict(data), oned_as="column", long_field_names=True)
    return path


# ----------------------------------------------------------------------------- MAT v7.3
def _header_v73() -> bytes:
    now = _dt.datetime(2026, 1, 2, 3, 4, 5).strftime("%a %b %d %H:%M:%S %Y")
    text = f"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: {now} HDF5 schema 1.00 ."
    head = text.encode("ascii").ljust(116, b" ")
    head += b"\x00" * 8  # subsystem data offset
    head += b"\x00\x02"  # version 0x0200 (little-endian file: stored as 00 02)
    head += b"IM"  # endian indicator
    return head.ljust(512, b"\x00")


def _fields_attr(names: list[str]) -> Any:
    import h5py

    vl = h5py.vlen_dtype(np.dtype("S1"))
    out = np.empty(len(names), dtype=object)
    for i, n in enumerate(names):
        out[i] = np.array([c.encode("ascii") for c in n], dtype="S1")
    return out, vl


def _write_v73_value(f: Any, parent: Any, name: str, value: Any) -> None:
    import h5py

    if isinstance(value, Mapping):
        g = parent.create_group(name)
        g.attrs["MATLAB_class"] = np.bytes_(b"struct")
        names = list(value)
        data, vl = _fields_attr(names)
        g.attrs.create("MATLAB_fields", data, dtype=vl)
        for k in names:
            _write_v73_value(f, g, k, value[k])
        return
    if isinstance(value, Cell):
        import h5py

        refs_group = f.require_group("#refs#")
        refs = []
        for i, item in enumerate(value):
            key = f"{parent.name.strip('/').replace('/', '_')}_{name}_cell{i}"
            _write_v73_value(f, refs_group, key, item)
            refs.append(refs_group[key].ref)
        arr = np.array(refs, dtype=h5py.ref_dtype).reshape(1, -1)  # MATLAB 1×k cell
        ds = parent.create_dataset(name, data=arr.T)
        ds.attrs["MATLAB_class"] = np.bytes_(b"cell")
        return
    if isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        _write_v73_struct_array(f, parent, name, value)
        return
    if isinstance(value, str):
        codes = np.array([ord(c) for c in value], dtype=np.uint16).reshape(1, -1)  # 1×L
        ds = parent.create_dataset(name, data=codes.T)  # h5 shape (L, 1)
        ds.attrs["MATLAB_class"] = np.bytes_(b"char")
        ds.attrs["MATLAB_int_decode"] = np.int32(2)
        return
    if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        refs_group = f.require_group("#refs#")
        refs = []
        for i, s in enumerate(value):
            codes = np.array([ord(c) for c in s], dtype=np.uint16).reshape(1, -1)
            ds = refs_group.create_dataset(
                f"{parent.name.strip('/').replace('/', '_')}_{name}_{i}", data=codes.T
            )
            ds.attrs["MATLAB_class"] = np.bytes_(b"char")
            ds.attrs["MATLAB_int_decode"] = np.int32(2)
            refs.append(ds.ref)
        arr = np.array(refs, dtype=h5py.ref_dtype).reshape(1, -1)  # MATLAB 1×k cell
        ds = parent.create_dataset(name, data=arr.T)
        ds.attrs["MATLAB_class"] = np.bytes_(b"cell")
        return
    arr = np.asarray(value)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(-1, 1)  # MATLAB N×1 column
    cls = _CLASS[str(arr.dtype)]
    stored = arr.astype(np.uint8) if arr.dtype == np.bool_ else arr
    # MATLAB is column-major: the dataset holds the transpose (h5 shape = MATLAB shape reversed)
    ds = parent.create_dataset(name, data=np.ascontiguousarray(stored.T))
    ds.attrs["MATLAB_class"] = np.bytes_(cls.encode())
    if cls == "logical":
        ds.attrs["MATLAB_int_decode"] = np.int32(1)


def _write_v73_struct_array(f: Any, parent: Any, name: str, items: list[Mapping[str, Any]]) -> None:
    """A 1×M struct array: a group of same-shaped reference datasets (no MATLAB_class on them)."""
    import h5py

    g = parent.create_group(name)
    g.attrs["MATLAB_class"] = np.bytes_(b"struct")
    refs_group = f.require_group("#refs#")
    for field_name in items[0]:
        refs = []
        for i, item in enumerate(items):
            key = f"{g.name.strip('/').replace('/', '_')}_{field_name}_{i}"
            _write_v73_value(f, refs_group, key, item[field_name])
            refs.append(refs_group[key].ref)
        arr = np.array(refs, dtype=h5py.ref_dtype).reshape(1, -1)  # MATLAB 1×M
        g.create_dataset(field_name, data=arr.T)


def write_mat_v73(path: Path, data: Mapping[str, Any]) -> Path:
    """Write ``data`` as MATLAB writes ``save -v7.3``: 512-byte user block with the text header,
    struct groups (``MATLAB_class``, ``MATLAB_fields``), column-major datasets, cells as references.
    """
    import h5py

    with h5py.File(path, "w", userblock_size=512, libver="earliest") as f:
        for k, v in data.items():
            _write_v73_value(f, f, k, v)
    with path.open("r+b") as fh:
        fh.write(_header_v73())
    return path


# ----------------------------------------------------------------------------- tables
def _fmt(v: Any) -> str:
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, bool | np.bool_):
        return "True" if v else "False"
    return str(v)


def write_csv(
    path: Path,
    columns: Mapping[str, NDArray[Any]],
    *,
    header_rows: int = 1,
    sep: str = ",",
    units: Mapping[str, str] | None = None,
) -> Path:
    """Write columns exactly (floats with ``repr``). ``header_rows=2`` splits labels at the first
    ``"."`` into two header rows; ``units`` adds a ``unit`` header row."""
    labels = list(columns)
    lines: list[str] = []
    if header_rows == 1:
        lines.append(sep.join(labels))
    else:
        top = [lab.split(".", 1)[0] for lab in labels]
        bottom = [lab.split(".", 1)[1] if "." in lab else "" for lab in labels]
        lines += [sep.join(top), sep.join(bottom)]
    if units is not None:
        lines.append(sep.join(["unit"] + [units.get(lab, "") for lab in labels[1:]]))
    n = len(next(iter(columns.values())))
    cols = [np.asarray(columns[lab]) for lab in labels]
    for i in range(n):
        lines.append(sep.join(_fmt(c[i]) for c in cols))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- controller log
class ControllerLog:
    """A synthetic knee-prosthesis controller log with known values (see :func:`controller_log`)."""

    def __init__(self, data: dict[str, Any], hs_times_s: NDArray[np.float64]) -> None:
        self.data = data
        self.hs_times_s = hs_times_s

    @property
    def outputs(self) -> dict[str, Any]:
        out: dict[str, Any] = self.data["ControllerOutputs"]
        return out

    @property
    def sensors(self) -> dict[str, Any]:
        out: dict[str, Any] = self.data["Sensors"]
        return out


def controller_log(
    *, seconds: float = 6.0, rate_hz: float = 500.0, sensor_rate_hz: float = 1000.0, seed: int = 0
) -> ControllerLog:
    """A struct-of-arrays log like a MATLAB/LabVIEW prosthesis controller writes.

    ``ControllerOutputs`` (``rate_hz``): ``time_out`` [s], ``knee_angle`` [rad] and
    ``knee_velocity`` [rad/s] from the encoder, ``load_cell_Fz`` [N], impedance parameters
    ``K`` [N·m/rad], ``B`` [N·m·s/rad], ``theta_e`` [rad] as N×4 (one column per FSM phase),
    ``fsm_state`` (int32, 0..3), ``HS`` (logical heel-strike flag, one true sample per strike),
    ``dt`` (the sample period, a scalar) and ``knee_angle_unit`` (text). ``Sensors``
    (``sensor_rate_hz``): its own ``t`` [s], ``shank_gyro`` M×3 [rad/s] and a nested struct
    ``LoadCell`` with ``Fz``/``Mx`` (same clock as ``Sensors.t``).
    """
    rng = np.random.default_rng(seed)
    n = round(seconds * rate_hz)
    t = np.arange(n) / rate_hz + 0.25  # the controller's clock does not start at zero
    stride = 1.1
    phase = ((t - 0.25) % stride) / stride
    knee = 0.35 * np.sin(2 * np.pi * phase) ** 2 + 0.01 * rng.standard_normal(n)
    vel = np.gradient(knee, t)
    fsm = np.minimum((phase * 4).astype(np.int32), 3).astype(np.int32)
    hs = np.zeros(n, dtype=bool)
    hs[1:] = phase[1:] < phase[:-1]  # a new stride starts: one true sample per heel strike
    fz = np.where(phase < 0.6, 700.0 * np.sin(np.pi * phase / 0.6), 0.0) + rng.normal(0, 2, n)
    k = np.tile(np.array([120.0, 90.0, 10.0, 25.0]), (n, 1))
    b = np.tile(np.array([2.5, 1.5, 0.3, 0.6]), (n, 1))
    th = np.tile(np.radians([15.0, 5.0, 60.0, 5.0]), (n, 1))
    update = n // 2  # the impedance changes half way
    k[update:] += 5.0
    th[update:, 2] += np.radians(2.0)
    m = round(seconds * sensor_rate_hz)
    ts = np.arange(m) / sensor_rate_hz + 0.25  # same start, own clock at another rate
    gyro = np.stack([np.sin(ts), np.cos(2 * ts), 0.1 * ts], axis=1)
    lc_fz = 650.0 * np.clip(np.sin(2 * np.pi * ts / stride), 0, None) + rng.normal(0, 1, m)
    lc_mx = 0.01 * lc_fz
    data: dict[str, Any] = {
        "ControllerOutputs": {
            "time_out": t,
            "knee_angle": knee,
            "knee_angle_unit": "rad",
            "knee_velocity": vel,
            "load_cell_Fz": fz,
            "K": k,
            "B": b,
            "theta_e": th,
            "fsm_state": fsm,
            "HS": hs,
            "dt": np.float64(1.0 / rate_hz),
        },
        "Sensors": {
            "t": ts,
            "shank_gyro": gyro,
            "LoadCell": {"Fz": lc_fz, "Mx": lc_mx},
        },
        "subject_id": "TF03",
    }
    return ControllerLog(data, t[hs])


# ----------------------------------------------------------------------------- C3D
def write_c3d(
    path: Path,
    *,
    frames: int = 40,
    point_rate: float = 200.0,
    analog_per_frame: int = 5,
    first_frame0: int = 100,
    trial_start_param: bool = True,
    events: list[tuple[str, str, float]] | None = None,
) -> dict[str, Any]:
    """A small C3D with known values via ezc3d; returns the arrays written.

    Points ``RKneeAngles`` (x = 1.5·i deg, y = −i, z = 7) and marker ``M1`` (100 + i mm);
    analog ``Fz1`` = 0.25·j N; the first stored frame is capture frame ``first_frame0`` (0-based),
    stated in the header and, with ``trial_start_param``, in ``TRIAL:ACTUAL_START_FIELD``.
    ``events`` are (context, label, seconds from capture start).
    """
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [point_rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("RKneeAngles", "M1")
    c["parameters"]["ANALOG"]["RATE"]["value"] = [point_rate * analog_per_frame]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fz1",)
    c.add_parameter("POINT", "ANGLES", ["RKneeAngles"])
    c.add_parameter("POINT", "ANGLE_UNITS", ["deg"])
    c.add_parameter("ANALOG", "UNITS", ["N"])
    pts = np.zeros((4, 2, frames))
    pts[3] = 1.0
    i = np.arange(frames, dtype=np.float64)
    pts[0, 0], pts[1, 0], pts[2, 0] = 1.5 * i, -i, 7.0
    pts[:3, 1] = 100.0 + i
    c["data"]["points"] = pts
    analog = np.arange(frames * analog_per_frame, dtype=np.float64) * 0.25
    c["data"]["analogs"] = analog.reshape(1, 1, -1)
    ev = (
        events
        if events is not None
        else [("Right", "Foot Strike", 0.55), ("Left", "Foot Off", 0.6)]
    )
    c.add_parameter("EVENT", "USED", [len(ev)])
    c.add_parameter("EVENT", "CONTEXTS", [e[0] for e in ev])
    c.add_parameter("EVENT", "LABELS", [e[1] for e in ev])
    c.add_parameter("EVENT", "TIMES", np.array([[0.0] * len(ev), [e[2] for e in ev]]))
    c.add_parameter("PROCESSING", "Bodymass", [72.5])
    c.add_parameter("PROCESSING", "Height", [1800.0])
    if trial_start_param:
        c.add_parameter("TRIAL", "ACTUAL_START_FIELD", [first_frame0 + 1, 0])
    c["header"]["points"]["first_frame"] = first_frame0
    c.write(str(path))
    return {"points": pts, "analog": analog}

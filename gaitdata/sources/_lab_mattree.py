"""MAT-file trees: v4/v5 (scipy.io.loadmat) and v7.3 (HDF5 via h5py) as one flat structure.

A file becomes a list of :class:`MatArray` leaves, each under a *struct path*: ``""`` for
top-level variables, ``"ControllerOutputs"`` for the fields of a top-level struct,
``"Sensors.LoadCell"`` for a nested struct, ``"trials[2]"`` for element 2 (0-based, MATLAB
linear order) of a struct array or of a cell array of structs. Shapes are MATLAB's (rows ×
columns, column-major in v7.3 files: h5py's shape reversed); loaders return arrays in that
MATLAB orientation.

MATLAB v7.3 layout read here: a 512-byte user block with the text header, one HDF5 object per
variable; structs are groups with ``MATLAB_class = "struct"`` (field order from the
``MATLAB_fields`` attribute when present), arrays are datasets with ``MATLAB_class``
(``double``, ``single``, ``int8``…``uint64``, ``logical`` stored as uint8, ``char`` stored as
uint16, ``cell`` stored as object references into ``#refs#``), ``MATLAB_empty = 1`` for empty
arrays; a struct *array* is a group of same-shaped reference datasets without ``MATLAB_class``
(element i becomes ``name[i]``). HDF5 files without ``MATLAB_class`` attributes keep h5py's
row-major shapes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import SourceError
from gaitdata.sources._lab_isolate import read_isolated
from gaitdata.sources._lab_matbase import MatArray, MatTree, add_struct, join_path, walk_v5

__all__ = ["MatArray", "MatTree", "load_tree", "loadmat_v5"]

def loadmat_v5(path: Path) -> dict[str, Any]:
    """scipy's ``loadmat`` with the reader's options (run in a child by :func:`_load_v5`)."""
    import warnings

    import scipy.io as sio

    with warnings.catch_warnings():  # class objects: "Duplicate variable name None"
        warnings.simplefilter("ignore", sio.matlab.MatReadWarning)
        data: dict[str, Any] = sio.loadmat(
            str(path), squeeze_me=False, struct_as_record=True, chars_as_strings=True
        )
    return data


def _load_v5(path: Path) -> MatTree:
    # scipy's C code segfaults on some damaged files: read in a forked child (_lab_isolate)
    import scipy.io  # noqa: F401  # imported once, here: the child inherits it

    try:
        data = read_isolated(
            lambda: loadmat_v5(path),
            path,
            reader="scipy's MAT v5 reader (scipy.io.loadmat)",
            expected="a readable MATLAB v4/v5/v7 or v7.3 MAT-file",
            advice="check the file (complete? copied intact?) and save it again from MATLAB",
        )
    except SourceError:
        raise
    except Exception as err:  # scipy raises MatReadError, IndexError, ValueError, ... on damage
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise SourceError(
            f"{path}: cannot read the MAT file (damaged or truncated?): {msg}"
        ) from err
    header = data.get("__header__", b"")
    text = header.decode("latin-1", "replace") if isinstance(header, bytes) else str(header)
    from gaitdata.sources._lab_mcos import has_objects, load_objects

    if has_objects(data):  # table, string, datetime …: opaque to scipy
        tree: MatTree = load_objects(path, "5", text.strip())
        return tree
    structs: dict[str, list[MatArray]] = {}
    notes: list[str] = []
    for name, v in data.items():
        if name.startswith("__"):
            continue
        walk_v5(v, "", name, structs, notes)
    return MatTree(version="5", header=text.strip(), structs=structs, notes=notes)


# --------------------------------------------------------------------------- v7.3 (h5py)
def _attr_str(obj: Any, key: str) -> str | None:
    v = obj.attrs.get(key)
    if v is None:
        return None
    if isinstance(v, bytes):
        return v.decode("ascii", "replace")
    if isinstance(v, np.ndarray) and v.dtype.kind == "S":
        return b"".join(v.reshape(-1)).decode("ascii", "replace")
    return str(v)


def _h5_char(arr: NDArray[Any]) -> str:
    a = np.asarray(arr)
    if a.ndim >= 2:
        a = a.T  # MATLAB orientation: rows of text
        return "\n".join("".join(chr(int(c)) for c in row) for row in a)
    return "".join(chr(int(c)) for c in a.reshape(-1))


def _h5_cellstr(f: Any, ds: Any) -> list[str] | None:
    import h5py

    out: list[str] = []
    refs = np.asarray(ds[()])
    for ref in refs.T.reshape(-1, order="F"):
        try:
            target = f[ref]
        except (ValueError, KeyError, TypeError):
            return None
        if not isinstance(target, h5py.Dataset) or _attr_str(target, "MATLAB_class") != "char":
            return None
        out.append("" if target.attrs.get("MATLAB_empty", 0) else _h5_char(target[()]))
    return out


def _h5_deref_all(f: Any, ds: Any) -> list[Any]:
    """The objects a reference dataset points to, MATLAB linear order ([] when any dangles)."""
    try:
        refs = np.asarray(ds[()])
        return [f[r] for r in refs.T.reshape(-1, order="F")]
    except (ValueError, KeyError, TypeError):
        return []


def _h5_walk(
    f: Any, obj: Any, path: str, name: str, structs: dict[str, list[MatArray]], notes: list[str]
) -> None:
    import h5py

    mclass = _attr_str(obj, "MATLAB_class")
    if isinstance(obj, h5py.Group):
        sub = join_path(path, name)
        if mclass not in (None, "struct"):
            add_struct(structs, path)
            notes.append(f"{sub}: MATLAB {mclass} object (not mappable)")
            return
        if _is_struct_array(obj):
            _h5_struct_array(f, obj, sub, structs, notes)
            return
        add_struct(structs, sub)
        order: list[str] = list(obj.keys())
        fields_attr = obj.attrs.get("MATLAB_fields")
        if fields_attr is not None:
            try:
                named = [b"".join(np.asarray(x).reshape(-1)).decode() for x in fields_attr]
                order = [n for n in named if n in obj] + [n for n in order if n not in named]
            except (TypeError, ValueError, UnicodeDecodeError):
                pass
        for n in order:
            _h5_walk(f, obj[n], sub, n, structs, notes)
        return
    if not isinstance(obj, h5py.Dataset):
        return
    add_struct(structs, path)
    matlab = mclass is not None
    h5shape = tuple(int(s) for s in obj.shape)
    if matlab and obj.attrs.get("MATLAB_empty", 0):
        structs[path].append(
            MatArray(path, name, (0, 0), mclass or "double", lambda: np.empty((0, 0)))
        )
        return
    shape = h5shape[::-1] if matlab else h5shape

    def load(ds: Any = obj, matlab: bool = matlab, mclass: str | None = mclass) -> NDArray[Any]:
        a = np.asarray(ds[()])
        if matlab:
            a = a.T
        if mclass == "logical":
            a = a.astype(np.bool_)
        return a

    if mclass == "char":
        structs[path].append(MatArray(path, name, shape, "char", load, text=_h5_char(obj[()])))
    elif mclass == "cell" or obj.dtype.kind == "O":
        targets = _h5_deref_all(f, obj)
        if targets and all(isinstance(x, h5py.Group) for x in targets):
            for i, x in enumerate(targets):  # a cell of structs: element i is "name[i]"
                _h5_walk(f, x, path, f"{name}[{i}]", structs, notes)
            return
        structs[path].append(MatArray(path, name, shape, "cell", load, cellstr=_h5_cellstr(f, obj)))
    elif obj.dtype.names is not None:
        notes.append(f"{join_path(path, name)}: compound dataset (complex or record; not mappable)")
        structs[path].append(MatArray(path, name, shape, "complex", load))
    elif obj.dtype.kind in "biuf":
        cls = mclass or {"float64": "double", "float32": "single", "bool": "logical"}.get(
            str(obj.dtype), str(obj.dtype)
        )
        structs[path].append(MatArray(path, name, shape, cls, load))
    else:
        structs[path].append(MatArray(path, name, shape, str(obj.dtype), load))


def _is_struct_array(group: Any) -> bool:
    """MATLAB stores a struct *array* as a group whose fields are same-shaped datasets of object
    references without ``MATLAB_class`` (a 1×1 struct holds its fields directly)."""
    import h5py

    kids = [group[k] for k in group]
    return bool(kids) and all(
        isinstance(k, h5py.Dataset)
        and k.dtype == h5py.ref_dtype
        and "MATLAB_class" not in k.attrs
        and k.shape == kids[0].shape
        for k in kids
    )


def _h5_struct_array(
    f: Any, group: Any, sub: str, structs: dict[str, list[MatArray]], notes: list[str]
) -> None:
    names = list(group.keys())
    refs = {n: np.asarray(group[n][()]).T.reshape(-1, order="F") for n in names}
    count = len(next(iter(refs.values())))
    for i in range(count):
        elem = f"{sub}[{i}]"
        add_struct(structs, elem)
        for n in names:
            try:
                target = f[refs[n][i]]
            except (ValueError, KeyError, TypeError):
                notes.append(f"{elem}.{n}: dangling reference (skipped)")
                continue
            _h5_walk(f, target, elem, n, structs, notes)


def _load_v73(path: Path) -> MatTree:
    try:
        import h5py
    except ImportError as err:  # pragma: no cover - h5py is in the "lab" extra
        raise SourceError(
            f"{path}: MATLAB v7.3 files need h5py: pip install 'gaitdata[lab]'"
        ) from err
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise SourceError(f"{path}: cannot open the MATLAB v7.3 (HDF5) file: {err}") from err
    with path.open("rb") as fh:
        head = fh.read(116).decode("latin-1", "replace").rstrip("\x00 ")
    from gaitdata.sources._lab_mcos import has_objects_h5, load_objects

    if has_objects_h5(f):  # table, string, datetime …: references h5py cannot decode
        f.close()
        objects: MatTree = load_objects(path, "7.3", head.strip())
        return objects
    structs: dict[str, list[MatArray]] = {}
    notes: list[str] = []
    for name in f:
        if name.startswith("#"):
            continue
        _h5_walk(f, f[name], "", name, structs, notes)
    tree = MatTree(version="7.3", header=head.strip(), structs=structs, notes=notes)
    tree._h5 = f  # type: ignore[attr-defined]  # keep the file open for the lazy loaders
    return tree


def load_tree(path: Path) -> MatTree:
    """Read the structure of a MAT file (v4, v5/v7 or v7.3). Raises :class:`SourceError`."""
    if not path.is_file():
        raise SourceError(f"{path}: no such file")
    size = path.stat().st_size
    if size == 0:
        raise SourceError(f"{path}: empty file (0 bytes); expected a MATLAB .mat file")
    with path.open("rb") as fh:
        head = fh.read(128)
    if head[:19] == b"MATLAB 7.3 MAT-file" or head[:8] == b"\x89HDF\r\n\x1a\n":
        return _load_v73(path)
    import h5py

    if h5py.is_hdf5(str(path)):
        return _load_v73(path)
    if size < 128 and not head[:1].isascii():
        raise SourceError(f"{path}: truncated MAT file ({size} bytes)")
    return _load_v5(path)

"""Behaviour cloning: a torch MLP from observation features to action features (frames).

papers/il-vs-rl-transtibial-prosthesis-mujoco.txt, Sec. III-E: a multilayer perceptron trained to
reproduce the expert's ankle torque by minimising the mean-squared error between its predictions
and the expert's output. Here, for any frames ``X (n, d_in) -> Y (n, d_out)``:

- inputs and targets are standardised with the training split's mean and standard deviation
  (stored in the artifact; ``y = ŷ·σ_y + μ_y`` on the way out);
- ``hidden_sizes`` fully connected layers with ``activation``, a linear output;
- Adam(W) with ``learning_rate`` and decoupled ``weight_decay`` (torch's fused CPU kernel: one
  pass over all parameters per step), minibatches of ``batch_size``: each epoch the training
  tensors are gathered once in a seeded permutation and cut into contiguous slices; ``epochs``
  passes; float32 training, the loss summed on the device (one host synchronisation per epoch);
- ``validation_split``: that fraction of the episodes (of the rows when the frames carry no
  episode column) is held out, chosen by ``seed``; per epoch the training loss, the validation MSE
  (standardised units) and the validation MAE per output (SI) are recorded in ``history_``;
- ``torch.set_num_threads(1)`` during ``fit`` (restored after): on small MLPs more threads are
  slower on these machines; the same data, configuration and seed give bit-identical weights.

:meth:`predict` evaluates the stored float32 weights in float64 numpy (batch-invariant, no torch
needed). The deployable export (:meth:`BehaviourCloning.export`) is a TorchScript file holding the
standardisation and the network in float64: ``torch.jit.load(path)(x (n, d_in)) -> (n, d_out)``
(float64 out, any float input), no gaitdata needed; it agrees with :meth:`predict` to round-off
(tested to 1e-5 N·m / the output's unit, measured ~1e-13).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import ConfigError, DatasetFormatError
from learners.base import (
    ExampleData,
    Invalid,
    Learner,
    Param,
    integer,
    interval,
    one_of,
    register,
)

__all__ = ["BehaviourCloning", "as_frames"]

Array = NDArray[np.float64]


_UNITS = (("_nm", "N·m"), ("_rad_s", "rad/s"), ("_rad", "rad"), ("_m_s", "m/s"), ("_m", "m"),
          ("_n", "N"), ("_s", "s"))


def unit_of(name: str) -> str:
    """Unit from a name's suffix (``ankle_r_torque_nm`` -> ``N·m``); ``"1"`` when none."""
    low = name.lower()
    return next((u for suffix, u in _UNITS if low.endswith(suffix)), "1")


def _torch() -> Any:
    try:
        import torch
    except ImportError as err:  # pragma: no cover - torch is in the torch extra
        raise ImportError("BehaviourCloning needs torch: pip install 'gaitdata[torch]'") from err
    return torch


def _hidden_sizes() -> Param:
    def check(v: Any) -> tuple[int, ...]:
        if isinstance(v, int | np.integer) and not isinstance(v, bool):
            v = (v,)
        if not isinstance(v, list | tuple) or not v or not all(
            isinstance(h, int | np.integer) and not isinstance(h, bool) and 1 <= h <= 4096
            for h in v
        ):
            raise Invalid("a non-empty list of layer widths in [1, 4096]")
        return tuple(int(h) for h in v)

    return Param(check, "widths of the hidden layers")


class _Frames:
    """Checked frames: ``X (n, d_in)``, ``Y (n, d_out)`` float64, names, units, episodes."""

    def __init__(self, X: Any, Y: Any, *, x_names: list[str] | None = None,
                 y_names: list[str] | None = None, x_units: list[str | None] | None = None,
                 y_units: list[str | None] | None = None, episode: Any = None) -> None:
        x = np.asarray(X, dtype=np.float64)
        y = np.asarray(Y, dtype=np.float64)
        self.X = x.reshape(-1, 1) if x.ndim == 1 else x
        self.Y = y.reshape(-1, 1) if y.ndim == 1 else y
        self.x_names = list(x_names or [f"x{j}" for j in range(self.X.shape[1])])
        self.y_names = list(y_names or [f"y{j}" for j in range(self.Y.shape[1])])
        self.x_units = [u or unit_of(n) for n, u in
                        zip(self.x_names, x_units or [None] * len(self.x_names), strict=False)]
        self.y_units = [u or unit_of(n) for n, u in
                        zip(self.y_names, y_units or [None] * len(self.y_names), strict=False)]
        self.episode = None if episode is None else np.asarray(episode, dtype=np.int64)


def as_frames(data: Any, who: str) -> _Frames:
    """``data`` checked: :class:`gaitdata.frames.Frames` (or anything with ``X``, ``Y``,
    ``x_names``, ``y_names`` and optionally units and ``episode``), or a tuple ``(X, Y)``."""
    if isinstance(data, tuple | list) and len(data) == 2:
        fr = _Frames(data[0], data[1])
    elif all(hasattr(data, a) for a in ("X", "Y", "x_names", "y_names")):
        fr = _Frames(data.X, data.Y, x_names=list(data.x_names), y_names=list(data.y_names),
                       x_units=getattr(data, "x_units", None),
                       y_units=getattr(data, "y_units", None),
                       episode=getattr(data, "episode", None))
    else:
        raise DatasetFormatError(
            f"{who}: fit expects frames (X, Y and their names, e.g. from a dataset's frame "
            f"selection) or a tuple (X, Y) of arrays, got {type(data).__name__}"
        )
    problems = []
    if fr.X.ndim != 2 or fr.Y.ndim != 2 or fr.X.shape[0] != fr.Y.shape[0]:
        problems.append(f"{who}: X {fr.X.shape} and Y {fr.Y.shape} must be (n, d_in), (n, d_out)")
    elif fr.X.shape[0] < 2:
        problems.append(f"{who}: need at least 2 frames to fit, got {fr.X.shape[0]}")
    else:
        for what, a in (("X", fr.X), ("Y", fr.Y)):
            if not np.all(np.isfinite(a)):
                problems.append(f"{who}: non-finite values in {what}; drop those frames first")
        if len(fr.x_names) != fr.X.shape[1] or len(fr.y_names) != fr.Y.shape[1]:
            problems.append(f"{who}: {len(fr.x_names)}/{len(fr.y_names)} names for "
                            f"{fr.X.shape[1]}/{fr.Y.shape[1]} columns")
        if fr.episode is not None and fr.episode.shape != (fr.X.shape[0],):
            problems.append(f"{who}: episode must be ({fr.X.shape[0]},), got {fr.episode.shape}")
    if problems:
        raise DatasetFormatError(problems)
    return fr


def _activate(z: Array, activation: str) -> Array:
    if activation == "relu":
        return np.maximum(z, 0.0)
    if activation == "tanh":
        return np.tanh(z)
    if activation == "elu":
        return np.where(z > 0.0, z, np.expm1(np.minimum(z, 0.0)))
    from scipy.special import erf  # gelu (exact, as torch.nn.GELU)

    return np.asarray(0.5 * z * (1.0 + erf(z / math.sqrt(2.0))), dtype=np.float64)


def _split(fr: _Frames, fraction: float, seed: int) -> tuple[NDArray[np.int64],
                                                                 NDArray[np.int64]]:
    """Training and validation row indices (whole episodes held out when there are ≥ 2)."""
    n = fr.X.shape[0]
    rng = np.random.default_rng(seed)
    if fraction == 0.0:
        return np.arange(n), np.arange(0)
    if fr.episode is not None and len(np.unique(fr.episode)) >= 2:
        eps = np.unique(fr.episode)
        k = min(len(eps) - 1, max(1, math.ceil(fraction * len(eps))))
        held = rng.permutation(eps)[:k]
        val = np.isin(fr.episode, held)
    else:
        k = min(n - 1, max(1, math.ceil(fraction * n)))
        val = np.zeros(n, dtype=bool)
        val[rng.permutation(n)[:k]] = True
    return np.flatnonzero(~val), np.flatnonzero(val)


@register
class BehaviourCloning(Learner):
    """Behaviour cloning with an MLP (module docstring); ``data_kind = "frames"``."""

    data_kind: ClassVar[str] = "frames"
    cli_name: ClassVar[str | None] = "bc"
    description: ClassVar[str] = "behaviour cloning: a torch MLP from observation to action frames"
    paper: ClassVar[str | None] = "il-vs-rl-transtibial-prosthesis-mujoco.txt"
    params: ClassVar[dict[str, Param]] = {
        "hidden_sizes": _hidden_sizes(),
        "activation": one_of("relu", "tanh", "elu", "gelu"),
        "learning_rate": interval(0.0, 1.0),
        "epochs": integer(1, 100_000),
        "batch_size": integer(1, 1_000_000),
        "weight_decay": interval(0.0, 1.0, lo_closed=True),
        "validation_split": interval(0.0, 0.9, lo_closed=True, hi_closed=True),
        "seed": integer(0, 2**31 - 1),
    }
    _fitted_attrs: ClassVar[tuple[str, ...]] = ("weights_", "x_mean_", "y_mean_")

    def __init__(
        self,
        *,
        hidden_sizes: tuple[int, ...] | list[int] = (256, 256),
        activation: str = "relu",
        learning_rate: float = 1e-3,
        epochs: int = 50,
        batch_size: int = 256,
        weight_decay: float = 0.0,
        validation_split: float = 0.1,
        seed: int = 0,
    ) -> None:
        self._set_params(
            hidden_sizes=hidden_sizes, activation=activation, learning_rate=learning_rate,
            epochs=epochs, batch_size=batch_size, weight_decay=weight_decay,
            validation_split=validation_split, seed=seed,
        )
        self.hidden_sizes: tuple[int, ...]
        self.activation: str
        self.learning_rate: float
        self.epochs: int
        self.batch_size: int
        self.weight_decay: float
        self.validation_split: float
        self.seed: int
        self._module: Any = None

    # ------------------------------------------------------------------ fitting
    def fit(self, data: Any) -> BehaviourCloning:
        """Fit on frames ``X -> Y`` (:class:`gaitdata.frames.Frames` or a tuple ``(X, Y)``);
        returns ``self``."""
        torch = _torch()
        from learners._bc_torch import build_mlp

        fr = as_frames(data, type(self).__name__)
        train, val = _split(fr, self.validation_split, self.seed)
        x_mean, y_mean = fr.X[train].mean(axis=0), fr.Y[train].mean(axis=0)
        x_std = np.where(fr.X[train].std(axis=0) > 1e-12, fr.X[train].std(axis=0), 1.0)
        y_std = np.where(fr.Y[train].std(axis=0) > 1e-12, fr.Y[train].std(axis=0), 1.0)
        xs = torch.from_numpy(((fr.X - x_mean) / x_std).astype(np.float32))
        ys = torch.from_numpy(((fr.Y - y_mean) / y_std).astype(np.float32))
        x_tr, y_tr = xs[train], ys[train]
        x_va, y_va = xs[val], ys[val]
        y_scale = torch.from_numpy(y_std.astype(np.float32))
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        history: list[tuple[float, float]] = []
        val_mae: list[Array] = []
        try:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(self.seed)
                sizes = (fr.X.shape[1], *self.hidden_sizes, fr.Y.shape[1])
                net = build_mlp(sizes, self.activation)
                gen = torch.Generator().manual_seed(self.seed)
            opt = torch.optim.AdamW(net.parameters(), lr=self.learning_rate,
                                    weight_decay=self.weight_decay, fused=True)
            mse = torch.nn.functional.mse_loss
            n, bs = len(train), self.batch_size
            for _ in range(self.epochs):
                net.train()
                perm = torch.randperm(n, generator=gen)
                x_ep, y_ep = x_tr[perm], y_tr[perm]  # one gather per epoch, then views
                total = torch.zeros((), dtype=torch.float64)
                for i in range(0, n, bs):
                    xb, yb = x_ep[i : i + bs], y_ep[i : i + bs]
                    loss = mse(net(xb), yb)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    total += loss.detach() * len(xb)  # no host sync inside the epoch
                net.eval()
                with torch.no_grad():
                    if len(val):
                        err = net(x_va) - y_va
                        v = float(torch.mean(err**2))
                        val_mae.append((torch.mean(torch.abs(err), dim=0) * y_scale).double()
                                       .numpy())
                    else:
                        v = math.nan
                        val_mae.append(np.full(fr.Y.shape[1], np.nan))
                history.append((float(total) / n, v))
        finally:
            torch.set_num_threads(threads)
        self.weights_ = {k: v.detach().numpy().copy() for k, v in net.state_dict().items()}
        self.x_mean_, self.x_std_, self.y_mean_, self.y_std_ = x_mean, x_std, y_mean, y_std
        self.x_min_, self.x_max_ = fr.X[train].min(axis=0), fr.X[train].max(axis=0)
        self.x_names_, self.y_names_ = fr.x_names, fr.y_names
        self.x_units_, self.y_units_ = fr.x_units, fr.y_units
        self.history_ = np.asarray(history, dtype=np.float64).reshape(-1, 2)
        self.val_mae_ = np.asarray(val_mae, dtype=np.float64).reshape(-1, fr.Y.shape[1])
        self.n_train_, self.n_val_ = len(train), len(val)
        self.data_hash_ = _frames_hash(fr)
        self._module = None
        return self

    # ------------------------------------------------------------------ prediction
    def _deployed(self) -> Any:
        if self._module is None:
            torch = _torch()
            from learners._bc_torch import Deployed, build_mlp

            sizes = (len(self.x_names_), *self.hidden_sizes, len(self.y_names_))
            net = build_mlp(sizes, self.activation)
            net.load_state_dict({k: torch.from_numpy(np.asarray(v, dtype=np.float32))
                                 for k, v in self.weights_.items()})
            self._module = Deployed(net, self.x_mean_, self.x_std_, self.y_mean_,
                                    self.y_std_).eval()
        return self._module

    def _layers(self) -> list[tuple[Array, Array]]:
        keys = sorted({int(k.split(".")[0]) for k in self.weights_})
        return [(np.asarray(self.weights_[f"{i}.weight"], dtype=np.float64),
                 np.asarray(self.weights_[f"{i}.bias"], dtype=np.float64)) for i in keys]

    def predict(self, x: Any) -> Array:
        """Actions for observations ``x`` (d_in,) or (n, d_in) -> (d_out,) or (n, d_out), SI.

        Computed in float64 with numpy (``einsum``, no BLAS: a row's result does not depend on
        the batch it is in); the float64 TorchScript export agrees to round-off.
        """
        self._check_fitted("predict")
        a = np.asarray(x, dtype=np.float64)
        single = a.ndim == 1
        z = a.reshape(1, -1) if single else a
        if z.ndim != 2 or z.shape[1] != len(self.x_names_):
            raise ConfigError(
                f"BehaviourCloning: predict expects (n, {len(self.x_names_)}) observations "
                f"({', '.join(self.x_names_)}), got shape {a.shape}"
            )
        z = (z - self.x_mean_) / self.x_std_
        layers = self._layers()
        for i, (w, b) in enumerate(layers):
            z = np.einsum("nj,kj->nk", z, w) + b
            if i < len(layers) - 1:
                z = _activate(z, self.activation)
        out = z * self.y_std_ + self.y_mean_
        return np.asarray(out[0] if single else out, dtype=np.float64)

    @property
    def support_(self) -> tuple[Array, Array]:
        """The training inputs' range ``(x_min (d_in,), x_max (d_in,))``: outside it the network
        extrapolates (the open-loop replay flags such states)."""
        self._check_fitted("report the support")
        return self.x_min_, self.x_max_

    def export(self, path: str | Path) -> Path:
        """Write the TorchScript export (module docstring) atomically; returns the path."""
        from gaitdata.util import atomic_write

        self._check_fitted("export")
        torch = _torch()
        scripted = torch.jit.script(self._deployed())
        return atomic_write(path, lambda tmp: torch.jit.save(scripted, str(tmp)), suffix=".pt")

    # ------------------------------------------------------------------ reports
    def summary(self) -> dict[str, Any]:
        self._check_fitted("summarise")
        last = self.history_[-1]
        return {
            "learner": type(self).__name__,
            "n_train": self.n_train_,
            "n_val": self.n_val_,
            "epochs": self.epochs,
            "train_loss": float(last[0]),
            "val_mse": None if math.isnan(last[1]) else float(last[1]),
            "val_mae": {n: (None if math.isnan(v) else float(v))
                        for n, v in zip(self.y_names_, self.val_mae_[-1], strict=True)},
            "history": [{"epoch": i + 1, "train_loss": float(t),
                         "val_mse": None if math.isnan(v) else float(v)}
                        for i, (t, v) in enumerate(self.history_)],
        }

    def report_lines(self, tag: str = "") -> list[str]:
        self._check_fitted("report")
        head = f"{tag}: {self!r}" if tag else repr(self)
        lines = [head, f"{self.n_train_} training / {self.n_val_} validation frames",
                 "epoch  train MSE  val MSE (standardised)"]
        step = max(1, len(self.history_) // 10)
        for i in [*range(0, len(self.history_), step), len(self.history_) - 1]:
            t, v = self.history_[i]
            lines.append(f"{i + 1:5d}  {t:9.5f}  {v:9.5f}")
        for n, u, v in zip(self.y_names_, self.y_units_, self.val_mae_[-1], strict=True):
            lines.append(f"validation MAE {n}: {v:.4g} {u}")
        return lines

    def plots(self) -> dict[str, Callable[[Path], None]]:
        self._check_fitted("plot")
        hist = self.history_

        def write(path: Path) -> None:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(5, 3.2))
            ep = np.arange(1, len(hist) + 1)
            ax.semilogy(ep, hist[:, 0], label="training")
            if not np.all(np.isnan(hist[:, 1])):
                ax.semilogy(ep, hist[:, 1], label="validation")
            ax.set_xlabel("epoch")
            ax.set_ylabel("MSE (standardised)")
            ax.legend()
            fig.tight_layout()
            fig.savefig(path, dpi=110)
            plt.close(fig)

        return {"training.png": write}

    # ------------------------------------------------------------------ persistence
    def _fitted_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        fields = {
            "features": {"state": self.x_names_, "action": self.y_names_},
            "units": {"state": self.x_units_, "action": self.y_units_},
            "normaliser": {"kind": "standardise",
                           "rule": "x_n = (x - x_mean) / x_std; y = y_n * y_std + y_mean"},
            "data_hash": self.data_hash_,
            "evaluation": "validation split",
            "n_train": self.n_train_,
            "n_val": self.n_val_,
        }
        arrays: dict[str, NDArray[Any]] = {f"net.{k}": v for k, v in self.weights_.items()}
        arrays.update(x_mean=self.x_mean_, x_std=self.x_std_, y_mean=self.y_mean_,
                      y_std=self.y_std_, history=self.history_, val_mae=self.val_mae_,
                      x_min=self.x_min_, x_max=self.x_max_)
        return fields, arrays

    @classmethod
    def _restore(cls, config: dict[str, Any], doc: Mapping[str, Any],
                 arrays: Mapping[str, NDArray[Any]]) -> BehaviourCloning:
        obj = cls(**config)
        obj.weights_ = {k[4:]: np.asarray(v) for k, v in arrays.items() if k.startswith("net.")}
        obj.x_mean_ = np.asarray(arrays["x_mean"], dtype=np.float64)
        obj.x_std_ = np.asarray(arrays["x_std"], dtype=np.float64)
        obj.y_mean_ = np.asarray(arrays["y_mean"], dtype=np.float64)
        obj.y_std_ = np.asarray(arrays["y_std"], dtype=np.float64)
        obj.history_ = np.asarray(arrays["history"], dtype=np.float64)
        obj.x_min_ = np.asarray(arrays["x_min"], dtype=np.float64)
        obj.x_max_ = np.asarray(arrays["x_max"], dtype=np.float64)
        obj.val_mae_ = np.asarray(arrays["val_mae"], dtype=np.float64)
        feats, units = doc["features"], doc["units"]
        obj.x_names_, obj.y_names_ = list(feats["state"]), list(feats["action"])
        obj.x_units_, obj.y_units_ = list(units["state"]), list(units["action"])
        if obj.x_mean_.shape != (len(obj.x_names_),) or obj.y_mean_.shape != (len(obj.y_names_),):
            raise ValueError("normaliser shapes do not match the feature names")
        obj.n_train_, obj.n_val_ = int(doc["n_train"]), int(doc["n_val"])
        obj.data_hash_ = str(doc["data_hash"])
        return obj

    @classmethod
    def example_data(cls, seed: int = 0) -> ExampleData:
        """64 frames of 4 episodes (3 inputs -> 2 outputs), 5 states, a 16-unit MLP, 3 epochs."""
        from gaitdata.frames import Frames

        rng = np.random.default_rng(seed)
        x = rng.uniform(-1, 1, (64, 3))
        y = np.column_stack([np.sin(2 * x[:, 0]) + x[:, 1], x[:, 2] ** 2])
        data = Frames(x, y, x_names=["a_rad", "b_rad", "c_m"],
                      y_names=["torque_nm", "force_n"], episode=np.repeat(np.arange(4), 16))
        states = np.random.default_rng(seed + 7).uniform(-1, 1, (5, 3))
        return ExampleData(data, states, {"hidden_sizes": (16,), "epochs": 3, "batch_size": 16})


def _frames_hash(fr: _Frames) -> str:
    import hashlib

    h = hashlib.sha256()
    for a in (fr.X, fr.Y):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    h.update("\x1f".join([*fr.x_names, "|", *fr.y_names]).encode())
    return "sha256:" + h.hexdigest()

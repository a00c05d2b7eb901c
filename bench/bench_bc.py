"""Benchmark: learners.BehaviourCloning vs d3rlpy's BC on the same expert frames, side by side.

Data: expert demonstrations of the transtibial walker (``--episodes`` × ``--steps`` frames, full
observation, 17 → 1 right-ankle torque in N·m, original condition, no noise); one episode held out
for validation. Both learners get the same frames, the same MLP (``--hidden``, default 256 × 256
— the il-vs-rl demo's; ReLU), batch 256, Adam at 1e-3, no weight decay, standardised
observations, ``torch.set_num_threads(1)`` (set once for the process; ours also pins it inside
``fit``), float32 training, and the same number of training samples per epoch (d3rlpy: ⌊n/256⌋
minibatches, ours: every training frame once; ``--epochs`` epochs for d3rlpy, up to 4 × for ours).
Reported: training samples/s (fit wall time; imports, a warm-up fit of ours and d3rlpy's
``build_with_dataset`` — scaler fitting and network construction — excluded), validation MAE (N·m),
and the time our learner needs to reach d3rlpy's final validation MAE — the ratio at equal
validation error (the issue's measure). d3rlpy trains in one ``fitter`` over all epochs; the
validation predictions made between its epochs are not timed, ours (inside ``fit``) are. Each side
is fitted ``--repeats`` times, alternating d3rlpy / ours so that both see the same machine load,
and the run with the median wall time is reported (the validation histories are identical across
repeats: both are seeded).

Where the time goes (torch profiler, one epoch, 256 × 256, batch 256): ours ~71 % in the matrix
products (``aten::mm``/``addmm``), the rest ReLU forward/backward and the fused AdamW step — the
loop has no per-step host synchronisation (loss summed on the device, read once per epoch), one
gather of the permuted training tensors per epoch and contiguous slices after it. d3rlpy's step is
~49 % matrix products; the rest is its Python minibatch assembly (``sample_transition`` and the
transition picker, once per sampled frame), so its samples/s hardly depends on the network size
(≈ the same at 64 × 64 and 256 × 256) while ours is bound by the products at 256 × 256. A larger
batch does not help ours: samples/s stays flat (matrix-product bound) and the validation error per
sample gets worse (batch 512–2048 with √-scaled learning rates, measured), so batch 256 stays.

d3rlpy 2.8.1 declares ``gymnasium==1.0.0`` and needs the old ``gym`` package; a plain ``pip install
d3rlpy`` would downgrade gymnasium 1.4, and ``gym`` in the venv makes stable-baselines3 print gym's
deprecation notice on import. So it goes into a side folder, outside the venv (torch 2.13 and
gymnasium 1.4 untouched; d3rlpy runs with both)::

    pip install --no-deps --target .bench-deps d3rlpy==2.8.1 gym==0.26.2 gym-notices==0.1.0 \
        colorama==0.4.6 dataclasses-json==0.6.7 "marshmallow<4" structlog typing-inspect
    PYTHONPATH=$PWD:$PWD/.bench-deps .venv/bin/python bench/bench_bc.py
d3rlpy's continuous BC has a tanh-bounded deterministic policy, so its actions are min-max scaled
to [−1, 1] (MinMaxActionScaler) — the standard d3rlpy setup.

    options: [--episodes 6] [--steps 3000] [--epochs 10] [--our-epochs 40] [--hidden 256 256]
             [--repeats 3]

Measured on the shared 2-core machine at load ~1.3 (repeats within 1–5 %): 256 × 256: ours
127.4k samples/s, d3rlpy 47.2k — 2.70× at the same samples; ours reaches d3rlpy's 10-epoch
validation MAE (1.436 N·m) after 8 epochs, 0.94 s vs 3.14 s — 3.34× at equal validation error.
64 × 64: 400.5k vs 67.5k — 5.93×; d3rlpy's 1.583 N·m after our epoch 13, 0.49 s vs 2.20 s —
4.51×. (At load ~10: 2.92× / 3.61× and 6.30× / 4.80×.)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gaitdata.frames import Frames
from learners import BehaviourCloning


def expert_frames(episodes: int, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from gaitdata.lerobot import Dataset
    from replay.systems.transtibial.record import record_demonstrations

    with tempfile.TemporaryDirectory() as tmp:
        root = record_demonstrations(Path(tmp) / "demos", condition="original",
                                     seeds=range(episodes), steps=steps)
        ds = Dataset.open(root)
        x = ds.to_numpy("observation.state").astype(np.float64)
        y = ds.to_numpy("action").astype(np.float64).reshape(-1, 1)
        ep = ds.to_numpy("episode_index").reshape(-1)
    return x, y, ep


def ours(x: np.ndarray, y: np.ndarray, ep: np.ndarray, epochs: int,
         hidden: list[int]) -> dict[str, Any]:
    held = ep == ep.max()
    BehaviourCloning(epochs=1, hidden_sizes=[8]).fit((x[:512], y[:512]))  # warm-up
    # the held-out episode is the learner's own validation split: its per-epoch history gives the
    # validation MAE after every epoch of one timed fit
    fr_all = Frames(x, y, x_names=[f"x{j}" for j in range(x.shape[1])], y_names=["torque_nm"],
                    episode=np.where(held, 1, 0))
    bc = BehaviourCloning(hidden_sizes=hidden, epochs=epochs, batch_size=256,
                          learning_rate=1e-3, validation_split=0.5, seed=_seed_holding(1))
    t0 = time.perf_counter()
    bc.fit(fr_all)
    wall = time.perf_counter() - t0
    assert bc.n_val_ == int(held.sum()), "the validation split must be the held-out episode"
    maes = bc.val_mae_[:, 0].tolist()
    times = [wall * (i + 1) / epochs for i in range(epochs)]  # epochs take equal time
    return {"wall_s": wall, "samples_per_s": epochs * bc.n_train_ / wall, "val_mae": maes,
            "times": times, "n_train": bc.n_train_}


def _seed_holding(label: int) -> int:
    """A seed whose validation split (1 of 2 episodes) holds out episode ``label``."""
    for s in range(100):
        if np.random.default_rng(s).permutation(np.array([0, 1]))[0] == label:
            return s
    raise RuntimeError("no seed found")


def d3rlpy_bc(x: np.ndarray, y: np.ndarray, ep: np.ndarray, epochs: int,
              hidden: list[int]) -> dict[str, Any]:
    import d3rlpy
    from d3rlpy.logging import NoopAdapterFactory

    d3rlpy.seed(0)
    held = ep == ep.max()
    xt, yt, ept = x[~held], y[~held], ep[~held]
    terminals = np.zeros(len(xt))
    timeouts = np.zeros(len(xt))
    timeouts[np.flatnonzero(np.diff(ept))] = 1.0
    timeouts[-1] = 1.0
    data = d3rlpy.dataset.MDPDataset(xt.astype(np.float32), yt.astype(np.float32),
                                     np.zeros(len(xt), dtype=np.float32), terminals,
                                     timeouts=timeouts)
    algo = d3rlpy.algos.BCConfig(
        batch_size=256, learning_rate=1e-3,
        encoder_factory=d3rlpy.models.VectorEncoderFactory(hidden_units=hidden),
        observation_scaler=d3rlpy.preprocessing.StandardObservationScaler(),
        action_scaler=d3rlpy.preprocessing.MinMaxActionScaler(),
    ).create(device="cpu")
    steps_per_epoch = len(xt) // 256
    maes, times = [], []
    t_fit = 0.0
    algo.build_with_dataset(data)  # scalers and networks built outside the timed region
    fitter = algo.fitter(data, n_steps=epochs * steps_per_epoch,
                         n_steps_per_epoch=steps_per_epoch, logger_adapter=NoopAdapterFactory(),
                         show_progress=False, save_interval=10**9)
    t0 = time.perf_counter()
    for _ in fitter:  # one fitter for all epochs; it yields after each epoch
        t_fit += time.perf_counter() - t0
        times.append(t_fit)
        maes.append(float(np.mean(np.abs(algo.predict(x[held].astype(np.float32)).reshape(-1)
                                          - y[held].reshape(-1)))))
        t0 = time.perf_counter()  # the validation predictions above are not timed
    n = epochs * steps_per_epoch * 256
    return {"wall_s": t_fit, "samples_per_s": n / t_fit, "val_mae": maes, "times": times}


def _median(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run with the median fit wall time (the validation histories are identical: seeded)."""
    return sorted(runs, key=lambda r: r["wall_s"])[len(runs) // 2]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=6)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--our-epochs", type=int, default=None,
                   help="epochs our learner may take to reach d3rlpy's final validation MAE "
                   "(default 4 x --epochs)")
    p.add_argument("--hidden", type=int, nargs="+", default=[256, 256],
                   help="hidden layer widths of both MLPs (default 256 256, the demo's)")
    p.add_argument("--repeats", type=int, default=3,
                   help="timed fits per side, alternating d3rlpy / ours; the median is reported")
    a = p.parse_args()
    torch.set_num_threads(1)
    x, y, ep = expert_frames(a.episodes, a.steps)
    print(f"frames: {len(x)} ({a.episodes} episodes x {a.steps}), held-out episode "
          f"{int(ep.max())} ({int((ep == ep.max()).sum())} frames), {a.epochs} epochs each")
    print(f"MLP hidden sizes {a.hidden}, batch 256, Adam 1e-3, torch threads 1, "
          f"{a.repeats} alternating repeats (median)")
    refs, mines = [], []
    for _ in range(a.repeats):
        refs.append(d3rlpy_bc(x, y, ep, a.epochs, a.hidden))
        mines.append(ours(x, y, ep, a.our_epochs or 4 * a.epochs, a.hidden))
    ref, mine = _median(refs), _median(mines)
    target = ref["val_mae"][-1]
    reach = next((t for t, m in zip(mine["times"], mine["val_mae"], strict=True)
                  if m <= target), None)
    same = mine["val_mae"][a.epochs - 1]
    print("fit wall times (s): d3rlpy " + ", ".join(f"{r['wall_s']:.2f}" for r in refs)
          + f" for {a.epochs} epochs; ours " + ", ".join(f"{r['wall_s']:.2f}" for r in mines)
          + f" for {len(mine['val_mae'])} epochs")
    print(f"{'gaitdata BehaviourCloning':27s} {mine['samples_per_s']:10.0f} samples/s  "
          f"val MAE {same:.3f} N·m after {a.epochs} epochs, "
          f"{mine['val_mae'][-1]:.3f} after {len(mine['val_mae'])}")
    print(f"{'d3rlpy 2.8.1 BC':27s} {ref['samples_per_s']:10.0f} samples/s  fit "
          f"{ref['wall_s']:7.2f} s  val MAE {target:.3f} N·m after {a.epochs} epochs")
    print(f"throughput ratio (same samples): {mine['samples_per_s'] / ref['samples_per_s']:.2f}x")
    if reach is None:
        print(f"ours did not reach d3rlpy's final val MAE {target:.3f} N·m in "
              f"{len(mine['val_mae'])} epochs")
    else:
        epoch = next(i + 1 for i, m in enumerate(mine["val_mae"]) if m <= target)
        print(f"time to d3rlpy's final val MAE ({target:.3f} N·m): ours {reach:.2f} s (epoch "
              f"{epoch}) vs d3rlpy {ref['wall_s']:.2f} s -> {ref['wall_s'] / reach:.2f}x")


if __name__ == "__main__":
    main()

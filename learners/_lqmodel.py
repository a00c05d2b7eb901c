"""Q̂ from an identified linear model: least-squares system identification + exact policy iteration.

``QuadraticPolicyIteration(evaluation="model")``. Instead of fitting the Q-kernel S to the tuples'
Bellman equation (eq. 14–15, 15·…·21 numbers per phase from noisy differences), fit the *model* the
kernel derives from and evaluate each policy on it exactly (certainty equivalence; for a linear
system with the quadratic cost of eq. 7 the Q-function *is* the quadratic of eq. 13, so the policy
class is the paper's):

- ``"linear"``: ``x' = A x + B u + ε`` by least squares on the tuples (A, B free);
- ``"increment"``: ``x' = x + B u + ε`` — the state is an error that persists while the setting
  is unchanged and the action is an increment of the setting (the knee: eq. 3's impedance
  updates; the errors are a function of the impedance in force). B is the ``u`` block of the
  least-squares fit of ``x' − x`` on ``[u, x]``: the ``x`` block absorbs the measurement noise of
  x that reappears with the opposite sign in ``x' − x`` and that a behaviour policy with feedback
  correlates with u; it is not dynamics and is dropped (A = I).

Then Hewer's policy iteration from the zero policy on (A, B): evaluate ``u = −K x`` exactly (the
discounted Lyapunov equation ``P = Rx + KᵀRuK + γ(A − BK)ᵀP(A − BK)``), form
``S = [[Rx + γAᵀPA, γAᵀPB], [γBᵀPA, Ru + γBᵀPB]]`` (the Q-kernel of that policy, eq. 13) and
improve ``K = S_uu⁻¹ S_ux`` (eq. 16 without the box; ``predict`` applies the box, eq. 17). It
converges to the discounted Riccati kernel. The zero policy must be admissible, ``√γ·ρ(A) < 1``
(always so for the increment model, ρ = 1).

Parameter error (``uncertainty``, default 1). The least-squares estimate [Â B̂] is off by δ with
``Cov(δ_i, δ_j) = Σε_ij · C`` (C = (ZᵀZ)⁻¹ of the regressors); the cost to go of the next state
then has the expected extra ``E[(δμ)ᵀ P (δμ)] = tr(PΣε) · μᵀCμ`` for μ = [x; u]. Each
evaluation and the kernel carry ``γ·uncertainty·tr(PΣε)·C`` (the parameter error treated as
drawn afresh each update, as in LQR with multiplicative noise): a lever the tuples determine
poorly becomes expensive to use, a well-determined one is unaffected (C shrinks as 1/n). With
``uncertainty=0`` it is certainty equivalence, and on noise-free tuples Σε = 0 either way.

Why (datasets/knee-fsm-sim/SWEEP.md §12, measured): the knee's swing-duration effects are small
against the per-update noise; of the model's 6 numbers per phase, every duration lever the
policy needs is resolved at 4.6–8.9 standard errors from the demo's 280 tuples, where the
duration terms of an LSTD-Q kernel (15 numbers) flip sign between data realisations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitdata.errors import DatasetFormatError

__all__ = ["LinearModel", "identify", "model_policy_iteration"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LinearModel:
    """``x' = A x + B u``, in the coordinates it was fitted in: A (dx, dx), B (dx, du);
    ``noise_cov`` (dx, dx) the residual covariance Σε; ``coef_cov`` (p, p), p = dx + du, in
    ``[x; u]`` order, such that the least-squares estimates' covariance is
    ``Cov(row_i [A B], row_j [A B]) = Σε_ij · coef_cov`` (zero rows/columns for A when it is
    fixed); ``B_se`` (dx, du) the standard errors of B; ``noise_sd`` (dx,) = √diag Σε."""

    A: Array
    B: Array
    B_se: Array
    noise_sd: Array
    noise_cov: Array
    coef_cov: Array


def identify(x: Array, u: Array, x_next: Array, kind: str, who: str) -> LinearModel:
    """Least-squares model of ``x_next`` from ``x`` (n, dx) and ``u`` (n, du) (module doc)."""
    n, dx = x.shape
    du = u.shape[1]
    if n < dx + du + 2:
        raise DatasetFormatError(
            f"{who}: evaluation='model' needs at least {dx + du + 2} tuples to identify "
            f"x' from [x, u] ({dx} + {du} columns), got {n}; record more updates"
        )
    z = np.hstack([u, x])
    y = x_next - x if kind == "increment" else x_next
    coef, _, rank, _ = np.linalg.lstsq(z, y, rcond=None)
    if rank < dx + du:
        raise DatasetFormatError(
            f"{who}: evaluation='model': the tuples' [u, x] columns are linearly dependent "
            f"(rank {rank} of {dx + du}); the data do not excite every action — record "
            "exploratory updates"
        )
    res = y - z @ coef
    noise_cov = res.T @ res / max(n - dx - du, 1)
    inv = np.linalg.inv(z.T @ z)  # [u, x] order
    cov = np.zeros((dx + du, dx + du))  # [x, u] order
    cov[dx:, dx:] = inv[:du, :du]
    if kind != "increment":  # A estimated too
        cov[:dx, :dx] = inv[du:, du:]
        cov[:dx, dx:] = inv[du:, :du]
        cov[dx:, :dx] = inv[:du, du:]
    b: Array = np.asarray(coef[:du].T, dtype=np.float64)
    a: Array = np.eye(dx) if kind == "increment" else np.asarray(coef[du:].T, dtype=np.float64)
    sd: Array = np.sqrt(np.diag(noise_cov))
    se: Array = np.sqrt(np.outer(sd**2, np.diag(inv)[:du]))
    return LinearModel(a, b, se, sd, np.asarray(noise_cov, dtype=np.float64), cov)


def _lyapunov(a: Array, q: Array, gamma: float, m: Array, noise_cov: Array) -> Array:
    """``P = q + γ aᵀPa + γ tr(PΣε)·m`` by vectorisation (dx ≤ a few dozen): the discounted
    Lyapunov equation, with the expected extra cost of the model's parameter error when
    ``m ≠ 0`` (module doc)."""
    dx = a.shape[0]
    lhs = (
        np.eye(dx * dx)
        - gamma * np.kron(a.T, a.T)
        - gamma * np.outer(m.reshape(-1), noise_cov.reshape(-1))
    )
    p = np.linalg.solve(lhs, q.reshape(-1)).reshape(dx, dx)
    return 0.5 * (p + p.T)


def model_policy_iteration(
    model: LinearModel,
    rx: Array,
    ru: Array,
    gamma: float,
    max_iter: int,
    tol: float,
    who: str,
    uncertainty: float = 1.0,
) -> tuple[Array, list[float], int, bool]:
    """(S, ‖ΔS‖_F history, iterations, converged): Hewer's iteration on ``model`` (module doc);
    ``uncertainty`` scales the parameter-error term (0: certainty equivalence)."""
    a, b = model.A, model.B
    dx = a.shape[0]
    c = uncertainty * model.coef_cov  # (p, p), [x; u] order
    sig = model.noise_cov
    rho = float(np.max(np.abs(np.linalg.eigvals(a))))
    if np.sqrt(gamma) * rho >= 1.0:
        raise DatasetFormatError(
            f"{who}: evaluation='model': the identified A has spectral radius {rho:.3g}, so the "
            f"zero policy is not admissible at gamma={gamma:g} (needs √γ·ρ(A) < 1); use "
            "model='increment' when the actions are increments of a setting, or evaluation='lstd'"
        )
    k = np.zeros((b.shape[1], a.shape[0]))
    history: list[float] = []
    s_prev: Array | None = None
    s = np.zeros((a.shape[0] + b.shape[1],) * 2)
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        lift = np.vstack([np.eye(dx), -k])  # μ = [x; u] = lift · x under u = −K x
        p = _lyapunov(a - b @ k, rx + k.T @ ru @ k, gamma, lift.T @ c @ lift, sig)
        lam = np.linalg.eigvalsh(p) if np.all(np.isfinite(p)) else np.array([-np.inf])
        if lam[0] < -1e-9 * max(1.0, float(np.abs(lam).max())):
            raise DatasetFormatError(
                f"{who}: evaluation='model': the cost to go of policy {it} diverges under the "
                f"identified model and its parameter error (uncertainty={uncertainty:g}); fit "
                "with more tuples, uncertainty=0, or evaluation='lstd'"
            )
        ab = np.hstack([a, b])
        s = (np.block([[rx, np.zeros((dx, b.shape[1]))], [np.zeros((b.shape[1], dx)), ru]])
             + gamma * ab.T @ p @ ab + gamma * float(np.sum(p * sig)) * c)
        s = 0.5 * (s + s.T)
        k = np.asarray(np.linalg.solve(s[dx:, dx:], s[dx:, :dx]), dtype=np.float64)
        if s_prev is not None:
            d = float(np.linalg.norm(s - s_prev))
            history.append(d)
            if tol > 0 and d <= tol * max(1.0, float(np.linalg.norm(s))):
                converged = True
                break
        s_prev = s
    return s, history, it, converged

"""The rehab robot: a 2-DoF RR planar arm under time-delay-estimation impedance control.

papers/therapist-taught-gmm-gmr-foot-drop.txt, Sec. II-A and III-A. The paper reduced a 7-DoF
Motoman SIA-5F to a 2-DoF RR planar robot in the horizontal plane (gravity neutral, ``ḡ_r = 0``)
whose end effector moves the rope over a pulley, so one Cartesian axis (here ``x[1]``) is the
lift; the other (``x[0]``) is held. Plant (eq. 1), per episode, semi-implicit Euler at the
control rate::

    M_r(θ) θ̈ + C_r(θ, θ̇) θ̇ + f_r(θ̇) − J_rᵀ f_p = τ_r

with the RR inertia matrix (links as uniform rods) plus the gearboxes' reflected rotor inertia
``n² I`` on the diagonal (what makes a geared robot impossible to move by hand), Coriolis terms,
and viscous + Coulomb joint friction (``tanh`` smoothed) — none of which the controller knows
exactly. ``f_p`` is the force on the end effector measured by the wrist force sensor (rope and,
in demonstrations, the therapist's hand).

Controller (eq. 7), with the nominal model ``M̄_r``, ``C̄_r`` (the true link and rotor parameters
times ``nominal_fraction``), ``ḡ_r = f̄_r = 0`` (as the paper), and the time-delay estimate of
everything else (eq. 3–4) from the previous control step (T = one step)::

    Ñ = τ(t−T) + J_rᵀ f_p(t−T) − M̄_r θ̈(t−T) − C̄_r θ̇(t−T)
    ẍ* = ẍ_d − M_d⁻¹ [B_d (ẋ − ẋ_d) + K_d (x − x_d) − f_p]            (eq. 5 with f_d = f_p)
    τ = M̄_r J_r⁻¹ (ẍ* − J̇_r θ̇) + C̄_r θ̇ + Ñ − J_rᵀ f_p                 (eq. 6–7)

so the end effector behaves as the desired impedance ``M_d, B_d, K_d`` (per Cartesian axis). The
paper's values: M_d = 4.94 N·s²/m, B_d = 80.52 N·s/m; K_d = 0 for demonstrations and 311.29 N/m
for imitations; ẍ_d = ẋ_d = 0 and x_d from the regression (the simulator's defaults differ:
K_d = 911.29 N/m and ẋ_d from the GMR, :class:`.physics.HipLiftConfig`). ``θ̈(t−T)`` is the backward
difference of the measured joint velocities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["RobotParams", "TDEImpedance", "forward", "jacobian"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RobotParams:
    """RR arm: link lengths (m), link masses (kg), reflected rotor inertias (kg·m²), friction."""

    l1: float = 0.32
    l2: float = 0.30
    m1: float = 4.0
    m2: float = 3.0
    rotor1: float = 0.8
    rotor2: float = 0.4
    viscous1: float = 4.0
    viscous2: float = 2.5
    coulomb1: float = 2.0
    coulomb2: float = 1.2

    def scaled(self, f: float) -> RobotParams:
        """The nominal model: inertial parameters × ``f``, no friction (f̄_r = 0)."""
        return RobotParams(
            self.l1, self.l2, self.m1 * f, self.m2 * f, self.rotor1 * f, self.rotor2 * f,
            0.0, 0.0, 0.0, 0.0,
        )

    def mass(self, th: Array) -> tuple[Array, Array, Array]:
        """M_r(θ) entries (M11, M12, M22), each (E,)."""
        lc1, lc2 = 0.5 * self.l1, 0.5 * self.l2
        i1, i2 = self.m1 * self.l1**2 / 12.0, self.m2 * self.l2**2 / 12.0
        c2 = np.cos(th[:, 1])
        m22 = i2 + self.m2 * lc2**2
        m12 = m22 + self.m2 * self.l1 * lc2 * c2
        m11 = (i1 + self.m1 * lc1**2 + self.m2 * self.l1**2 + 2.0 * self.m2 * self.l1 * lc2 * c2
               + m22 + self.rotor1)
        return m11, m12, np.full_like(c2, m22 + self.rotor2)

    def coriolis(self, th: Array, dth: Array) -> Array:
        """C_r(θ, θ̇) θ̇, (E, 2)."""
        h = self.m2 * self.l1 * 0.5 * self.l2 * np.sin(th[:, 1])
        d1, d2 = dth[:, 0], dth[:, 1]
        return np.stack([-h * (2.0 * d1 * d2 + d2 * d2), h * d1 * d1], axis=1)

    def friction(self, dth: Array) -> Array:
        """f_r(θ̇), (E, 2): viscous + Coulomb (tanh with a 0.01 rad/s knee)."""
        v = np.array([self.viscous1, self.viscous2])
        c = np.array([self.coulomb1, self.coulomb2])
        out: Array = np.asarray(v * dth + c * np.tanh(dth / 0.01), dtype=np.float64)
        return out


def forward(p: RobotParams, th: Array) -> Array:
    """End-effector position (E, 2), m."""
    c1, s1 = np.cos(th[:, 0]), np.sin(th[:, 0])
    c12, s12 = np.cos(th[:, 0] + th[:, 1]), np.sin(th[:, 0] + th[:, 1])
    return np.stack([p.l1 * c1 + p.l2 * c12, p.l1 * s1 + p.l2 * s12], axis=1)


def jacobian(p: RobotParams, th: Array, dth: Array) -> tuple[Array, Array]:
    """(J (E, 2, 2), J̇θ̇ (E, 2))."""
    t1, t12 = th[:, 0], th[:, 0] + th[:, 1]
    c1, s1, c12, s12 = np.cos(t1), np.sin(t1), np.cos(t12), np.sin(t12)
    j = np.empty((th.shape[0], 2, 2))
    j[:, 0, 0] = -p.l1 * s1 - p.l2 * s12
    j[:, 0, 1] = -p.l2 * s12
    j[:, 1, 0] = p.l1 * c1 + p.l2 * c12
    j[:, 1, 1] = p.l2 * c12
    w1, w12 = dth[:, 0], dth[:, 0] + dth[:, 1]
    bias = np.stack(
        [-p.l1 * c1 * w1**2 - p.l2 * c12 * w12**2, -p.l1 * s1 * w1**2 - p.l2 * s12 * w12**2],
        axis=1,
    )
    return j, bias


def _mv(m11: Array, m12: Array, m22: Array, v: Array) -> Array:
    return np.stack([m11 * v[:, 0] + m12 * v[:, 1], m12 * v[:, 0] + m22 * v[:, 1]], axis=1)


def _jt(j: Array, f: Array) -> Array:
    """J_rᵀ f, (E, 2)."""
    out: Array = np.einsum("eij,ei->ej", j, f)
    return out


def _jinv(j: Array, v: Array) -> Array:
    """J_r⁻¹ v, (E, 2) (explicit 2×2 inverse)."""
    det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
    return np.stack(
        [(j[:, 1, 1] * v[:, 0] - j[:, 0, 1] * v[:, 1]) / det,
         (-j[:, 1, 0] * v[:, 0] + j[:, 0, 0] * v[:, 1]) / det],
        axis=1,
    )


class TDEImpedance:
    """Eq. 7 for E robots in lock step; keeps the delayed measurements for eq. 4."""

    def __init__(self, nominal: RobotParams, n: int) -> None:
        self.nominal = nominal
        self.tau_prev = np.zeros((n, 2))
        self.jtf_prev = np.zeros((n, 2))
        self.dth_prev = np.zeros((n, 2))
        self.th_prev = np.zeros((n, 2))
        self.started = False

    def torque(
        self, th: Array, dth: Array, f_p: Array, x_d: Array, m_d: Array, b_d: Array, k_d: Array,
        dt: float,
    ) -> Array:
        """τ_r (E, 2) for joint state θ, θ̇ (E, 2), sensed force f_p (E, 2), target x_d (E, 2).

        ``m_d``, ``b_d``, ``k_d`` (2,) or (E, 2): the desired impedance per Cartesian axis.
        """
        nom = self.nominal
        j, bias = jacobian(nom, th, dth)
        x = forward(nom, th)
        dx = np.einsum("eij,ej->ei", j, dth)
        acc_star = -(b_d * dx + k_d * (x - x_d) - f_p) / m_d  # ẍ_d = ẋ_d = 0
        m11, m12, m22 = nom.mass(th)
        jtf = _jt(j, f_p)
        if self.started:  # eq. 4: Ñ from the previous step
            ddth_prev = (dth - self.dth_prev) / dt
            pm = nom.mass(self.th_prev)
            n_tilde = (self.tau_prev + self.jtf_prev - _mv(*pm, ddth_prev)
                       - nom.coriolis(self.th_prev, self.dth_prev))
        else:
            n_tilde = np.zeros_like(dth)
        tau = _mv(m11, m12, m22, _jinv(j, acc_star - bias)) + nom.coriolis(th, dth) + n_tilde - jtf
        self.tau_prev, self.jtf_prev = tau, jtf
        self.dth_prev, self.th_prev = dth.copy(), th.copy()
        self.started = True
        return tau


def step_plant(
    p: RobotParams, th: Array, dth: Array, tau: Array, f_ext: Array, dt: float
) -> tuple[Array, Array]:
    """One semi-implicit Euler step of eq. 1: (θ, θ̇) after ``dt`` under τ and the EE force."""
    j, _ = jacobian(p, th, dth)
    rhs = tau + _jt(j, f_ext) - p.coriolis(th, dth) - p.friction(dth)
    m11, m12, m22 = p.mass(th)
    det = m11 * m22 - m12 * m12
    ddth = np.stack([(m22 * rhs[:, 0] - m12 * rhs[:, 1]) / det,
                     (-m12 * rhs[:, 0] + m11 * rhs[:, 1]) / det], axis=1)
    dth_new = dth + dt * ddth
    return th + dt * dth_new, dth_new


class FusedLoop:
    """Eq. 1 + eq. 7 for E robots, on (E,) columns (the batched runner's inner loop).

    The same equations as :class:`TDEImpedance` + :func:`step_plant` written without (E, 2)
    temporaries; ``tests/replay/systems/hip_lift/test_hip_lift.py`` checks that both give the same
    trajectory.
    """

    def __init__(self, true: RobotParams, nominal: RobotParams, th: Array,
                 m_d: Array, b_d: Array, k_d: Array, x_d_hold: float, dt: float) -> None:
        self.p, self.q = true, nominal
        self.t1, self.t2 = th[:, 0].copy(), th[:, 1].copy()
        self.w1 = np.zeros_like(self.t1)
        self.w2 = np.zeros_like(self.t1)
        self.m_d, self.b_d, self.k_d = (np.asarray(v, dtype=np.float64) for v in (m_d, b_d, k_d))
        self.x_hold = x_d_hold
        self.dt = dt
        self.prev: tuple[Array, ...] | None = None
        self.consts = [self.consts_of(true), self.consts_of(nominal)]

    @staticmethod
    def consts_of(p: RobotParams) -> tuple[float, float, float, float]:
        """(a, m22, h, rotor2) of the mass matrix: M11 = a + 2 h cos θ2, M12 = m22 + h cos θ2,
        M22 = m22 + rotor2 (kg·m²)."""
        lc1, lc2 = 0.5 * p.l1, 0.5 * p.l2
        i1, i2 = p.m1 * p.l1**2 / 12.0, p.m2 * p.l2**2 / 12.0
        m22 = i2 + p.m2 * lc2**2
        a = i1 + p.m1 * lc1**2 + p.m2 * p.l1**2 + m22 + p.rotor1
        return a, m22, p.m2 * p.l1 * lc2, p.rotor2

    def _mass(self, which: int, c2: Array) -> tuple[Array, Array, Array]:
        a, m22, hb, r2 = self.consts[which]
        return a + 2.0 * hb * c2, m22 + hb * c2, np.full_like(c2, m22 + r2)

    def ee(self) -> tuple[Array, Array, Array, Array]:
        """(x_hold, x_lift, ẋ_hold, ẋ_lift) of the end effector."""
        p = self.p
        c1, s1 = np.cos(self.t1), np.sin(self.t1)
        c12, s12 = np.cos(self.t1 + self.t2), np.sin(self.t1 + self.t2)
        x = p.l1 * c1 + p.l2 * c12
        y = p.l1 * s1 + p.l2 * s12
        vx = -(p.l1 * s1 + p.l2 * s12) * self.w1 - p.l2 * s12 * self.w2
        vy = (p.l1 * c1 + p.l2 * c12) * self.w1 + p.l2 * c12 * self.w2
        return x, y, vx, vy

    def step(self, f_lift: Array, x_d_lift: Array, v_d_lift: Array | float = 0.0
             ) -> tuple[Array, Array]:
        """Controller (eq. 7) then plant (eq. 1) for one step under the sensed lift-axis force.

        Returns the applied joint torques (τ1, τ2).
        """
        p, dt = self.p, self.dt
        t1, t2, w1, w2 = self.t1, self.t2, self.w1, self.w2
        c1, s1 = np.cos(t1), np.sin(t1)
        c12, s12 = np.cos(t1 + t2), np.sin(t1 + t2)
        c2, s2 = np.cos(t2), np.sin(t2)
        j11, j12 = -p.l1 * s1 - p.l2 * s12, -p.l2 * s12
        j21, j22 = p.l1 * c1 + p.l2 * c12, p.l2 * c12
        x = p.l1 * c1 + p.l2 * c12
        y = p.l1 * s1 + p.l2 * s12
        vx, vy = j11 * w1 + j12 * w2, j21 * w1 + j22 * w2
        w12 = w1 + w2
        bx = -p.l1 * c1 * w1 * w1 - p.l2 * c12 * w12 * w12
        by = -p.l1 * s1 * w1 * w1 - p.l2 * s12 * w12 * w12
        # eq. 5 with f_d = f_p: desired Cartesian acceleration (hold axis force 0)
        ax = -(self.b_d[0] * vx + self.k_d[0] * (x - self.x_hold)) / self.m_d[0]
        ay = -(self.b_d[1] * (vy - v_d_lift) + self.k_d[1] * (y - x_d_lift) - f_lift) / self.m_d[1]
        det = j11 * j22 - j12 * j21
        ux, uy = ax - bx, ay - by
        q1 = (j22 * ux - j12 * uy) / det
        q2 = (-j21 * ux + j11 * uy) / det
        n11, n12, n22 = self._mass(1, c2)
        hq = self.consts[1][2] * s2
        cc1, cc2 = -hq * (2.0 * w1 * w2 + w2 * w2), hq * w1 * w1
        jt1, jt2 = j21 * f_lift, j22 * f_lift  # Jᵀ f_p with f_p = (0, f_lift)
        if self.prev is not None:  # eq. 4
            tp1, tp2, jp1, jp2, wp1, wp2, mp11, mp12, mp22, cp1, cp2 = self.prev
            a1, a2 = (w1 - wp1) / dt, (w2 - wp2) / dt
            nt1 = tp1 + jp1 - (mp11 * a1 + mp12 * a2) - cp1
            nt2 = tp2 + jp2 - (mp12 * a1 + mp22 * a2) - cp2
        else:
            nt1 = nt2 = np.zeros_like(t1)
        tau1 = n11 * q1 + n12 * q2 + cc1 + nt1 - jt1
        tau2 = n12 * q1 + n22 * q2 + cc2 + nt2 - jt2
        self.prev = (tau1, tau2, jt1, jt2, w1, w2, n11, n12, n22, cc1, cc2)
        # plant, eq. 1
        m11, m12, m22 = self._mass(0, c2)
        hp = self.consts[0][2] * s2
        r1 = (tau1 + jt1 + hp * (2.0 * w1 * w2 + w2 * w2)
              - p.viscous1 * w1 - p.coulomb1 * np.tanh(w1 / 0.01))
        r2 = (tau2 + jt2 - hp * w1 * w1 - p.viscous2 * w2 - p.coulomb2 * np.tanh(w2 / 0.01))
        dm = m11 * m22 - m12 * m12
        self.w1 = w1 + dt * (m22 * r1 - m12 * r2) / dm
        self.w2 = w2 + dt * (-m12 * r1 + m11 * r2) / dm
        self.t1 = t1 + dt * self.w1
        self.t2 = t2 + dt * self.w2
        return tau1, tau2

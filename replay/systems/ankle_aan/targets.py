"""The ankle orthosis's target swing trajectory (papers/rl-aan-gait-training-adhdp.txt, eq. 4).

The per-cycle state S = [e_φ, e_p, e_rms] (eq. 5) and the stage cost (eq. 6) are generic and stay in
:mod:`gaitdata.gait.targets`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitdata.errors import ConfigError
from gaitdata.gait.targets import NORMATIVE_TOE_OFF_FRAC

__all__ = ["orthosis_target"]

FloatArray = NDArray[np.float64]


def orthosis_target(
    t_frac: ArrayLike,
    natural: ArrayLike,
    *,
    toe_off_frac: float = NORMATIVE_TOE_OFF_FRAC,
    k_frac: float = 0.3,
    sigma: float = 0.06,
    amplitude: float | None = None,
    phi_mu: float | None = None,
) -> FloatArray:
    """Target swing trajectory of eq. (4): θ_sr(φ) = θ(φ) + K·exp(−(φ − φ_μ)² / (2σ²)).

    ``t_frac`` (m,) cycle phase as a fraction (the paper's φ_a / 2π); ``natural`` (m,) the natural
    pattern θ(φ); φ_μ the phase of the swing maximum (``t >= toe_off_frac``) of ``natural`` unless
    given; K = ``k_frac`` × |swing peak − stance peak| of ``natural`` (30 % in the paper) unless
    ``amplitude`` is given; ``sigma`` in cycle fraction (the paper's σ = 6, in percent, is 0.06).
    Returns θ_sr (m,).
    """
    t = np.asarray(t_frac, dtype=np.float64)
    q = np.asarray(natural, dtype=np.float64)
    if not sigma > 0:
        raise ConfigError(
            f"sigma: expected a positive width (fraction of the cycle), got {sigma!r}"
        )
    swing = t >= toe_off_frac
    if not swing.any() or swing.all():
        raise ConfigError(
            f"toe_off_frac {toe_off_frac}: the cycle needs samples in stance and swing"
        )
    if phi_mu is None:
        phi_mu = float(t[swing][np.argmax(q[swing])])
    if amplitude is None:
        # the paper adds dorsiflexion (Fig. 2c): K > 0 whichever peak is the larger (for an
        # ankle curve the stance peak is, and a signed difference would lower the swing peak)
        amplitude = k_frac * abs(float(np.max(q[swing]) - np.max(q[~swing])))
    return q + amplitude * np.exp(-((t - phi_mu) ** 2) / (2.0 * sigma**2))

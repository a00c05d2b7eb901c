"""Dependency-free C99 for an :class:`~learners.export.model.ExportModel`: one .h and one .c.

The generated code uses ``<math.h>`` only, no dynamic memory and no mutable global state: every
number is a ``static const`` table, and the one piece of state (the settings in force and the
previous output) lives in a ``NAME_state`` struct the caller owns. ``real`` is ``float`` or
``double``, chosen at export. The public functions::

    unsigned NAME_predict(const NAME_real x[NAME_N_IN], const NAME_real *settings,
                          NAME_real u[NAME_N_OUT]);        /* the policy + the clamps, stateless */
    void     NAME_init(NAME_state *st, const NAME_real *settings);   /* NULL: the nominal */
    unsigned NAME_step(NAME_state *st, const NAME_real x[NAME_N_IN], NAME_real u[NAME_N_OUT]);
    void     NAME_predict_batch(long n, const NAME_real *x, const NAME_real *settings,
                                NAME_real *u, unsigned *flags);

They return a bit set of ``NAME_FLAG_*`` (:mod:`learners.export.model`): a non-finite input (or
setting) gives the documented safe output and ``NAME_FLAG_INPUT_NONFINITE``; a clamp that changed
the action sets its flag.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from learners.export.model import (
    FLAG_ACTION_BOUND,
    FLAG_INPUT_NONFINITE,
    FLAG_OUTPUT_NONFINITE,
    FLAG_RATE_LIMIT,
    FLAG_SAFE_RANGE,
    ExportModel,
)

__all__ = ["CSources", "c_sources", "test_main", "test_vectors_header"]

_MATH = {
    "double": {"exp": "exp", "tanh": "tanh", "erf": "erf", "expm1": "expm1", "sqrt": "sqrt"},
    "float": {"exp": "expf", "tanh": "tanhf", "erf": "erff", "expm1": "expm1f", "sqrt": "sqrtf"},
}


@dataclass(frozen=True)
class CSources:
    """The generated files: ``header`` (NAME.h), ``source`` (NAME.c)."""

    name: str
    header: str
    source: str


def _num(v: float, real: str) -> str:
    if math.isnan(v):
        raise ValueError("NaN in an exported table")
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    text = repr(float(v))
    if "e" not in text and "." not in text and "inf" not in text:
        text += ".0"
    return text + ("f" if real == "float" else "")


def _table(name: str, a: NDArray[np.float64], real: str, ctype: str | None = None) -> str:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.size == 0:
        arr = np.zeros((1,) * arr.ndim)

    def lit(v: float) -> str:
        return str(int(v)) if ctype is not None else _num(float(v), real)

    def nest(b: NDArray[np.float64], indent: int) -> str:
        pad = "    " * indent
        if b.ndim > 1:
            inner = ",\n".join(nest(c, indent + 1) for c in b)
            return f"{pad}{{\n{inner}\n{pad}}}"
        lines, line = [], ""
        for tok in (lit(float(v)) for v in b):
            if line and len(pad) + len(line) + len(tok) > 92:
                lines.append(line.rstrip())
                line = ""
            line += tok + ", "
        lines.append(line.rstrip().rstrip(","))
        return pad + "{" + ("\n" + pad + " ").join(lines) + "}"

    dims = "".join(f"[{d}]" for d in arr.shape)
    return f"static const {ctype or 'real'} {name}{dims} = {nest(arr, 0)};\n"


def _flat_table(name: str, a: NDArray[np.float64], real: str) -> str:
    return _table(name, np.asarray(a, dtype=np.float64).reshape(-1), real)


def _string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


# --------------------------------------------------------------------------- the cores


def _core_quadratic(m: ExportModel, real: str) -> str:
    a, meta = m.arrays, m.meta
    dx, du, npat, nph = meta["dx"], meta["du"], meta["n_patterns"], len(meta["phases"])
    tables = "".join([
        _table("Q_H", a["H"], real), _table("Q_G", a["G"], real), _table("Q_INV", a["INV"], real),
        _table("Q_XS", a["XS"], real), _table("Q_US", a["US"], real),
        _table("Q_BOUNDS", a["BOUNDS"], real), _table("Q_SAFE", a["SAFE"], real),
        _table("Q_HAS_SAFE", a["HAS_SAFE"], real, "unsigned char"),
        _table("Q_CODES", a["CODES"], real, "unsigned char"),
    ])
    return f"""\
#define NPH {nph}
#define DX {dx}
#define DU {du}
#define NPAT {npat}
/* Per phase: H = S_uu + ridge, G = S_ux (eq. 16-17), the inverse of every active-set system of
   the box QP (3^DU patterns: 0 free, 1 at the low, 2 at the high bound), the normalising scales,
   the action box (physical) and the safe range of the settings (physical). */
{tables}
static real clampr(real v, real lo, real hi)
{{
    return v < lo ? lo : (v > hi ? hi : v);
}}

/* argmin_u u'Hu + 2u'Gx subject to lo <= u <= hi (eq. 17), exactly: every active set's candidate
   u = INV (rhs), the feasible one of least objective (learners.qp). Normalised units. */
static void box_qp(int k, const real xn[DX], const real lo[DU], const real hi[DU], real u[DU])
{{
    real lin[DU], fixed[DU], rhs[DU], cand[DU], tol[DU];
    real best = INFINITY;
    int p, i, j, found = 0;
    for (i = 0; i < DU; ++i) {{
        real acc = 0;
        for (j = 0; j < DX; ++j) acc += Q_G[k][i][j] * xn[j];
        lin[i] = acc;
        tol[i] = (real)1e-9 * ((real)1 + ((isfinite(lo[i]) && isfinite(hi[i]))
                                           ? (real)(fabs(lo[i]) + fabs(hi[i])) : (real)0));
        u[i] = 0;
    }}
    for (p = 0; p < NPAT; ++p) {{
        int ok = 1;
        real obj = 0;
        for (i = 0; i < DU; ++i) {{
            unsigned char c = Q_CODES[p][i];
            fixed[i] = c == 1 ? lo[i] : (c == 2 ? hi[i] : (real)0);
            if (!isfinite(fixed[i])) ok = 0;
        }}
        if (!ok && p != 0) continue;
        for (i = 0; i < DU; ++i) {{
            if (Q_CODES[p][i] == 0) {{
                real acc = lin[i];
                for (j = 0; j < DU; ++j) acc += Q_H[k][i][j] * fixed[j];
                rhs[i] = -acc;
            }} else {{
                rhs[i] = fixed[i];
            }}
        }}
        for (i = 0; i < DU; ++i) {{
            real acc = 0;
            for (j = 0; j < DU; ++j) acc += Q_INV[k][p][i][j] * rhs[j];
            cand[i] = acc;
        }}
        for (i = 0; i < DU; ++i) {{
            real hu = 0;
            for (j = 0; j < DU; ++j) hu += cand[j] * Q_H[k][j][i];
            obj += cand[i] * (hu + (real)2 * lin[i]);
            if (!(cand[i] >= lo[i] - tol[i] && cand[i] <= hi[i] + tol[i])) ok = 0;
        }}
        if ((ok && obj < best) || (!found && p == 0)) {{
            if (ok) {{
                best = obj;
                found = 1;
            }}
            for (i = 0; i < DU; ++i) u[i] = cand[i];
        }}
    }}
    for (i = 0; i < DU; ++i) u[i] = clampr(u[i], lo[i], hi[i]);
}}

/* The Python policy's predict: per phase the box QP over the action bounds or, with the settings
   in force and a safe range, over the room left to it (learners.PhasedPolicy). */
static void policy_core(const real *x, const real *settings, real *u)
{{
    int k, i;
    for (k = 0; k < NPH; ++k) {{
        real lo[DU], hi[DU], lon[DU], hin[DU], xn[DX], un[DU];
        for (i = 0; i < DU; ++i) {{
            real blo = Q_BOUNDS[k][i][0], bhi = Q_BOUNDS[k][i][1];
            if (settings != 0 && Q_HAS_SAFE[k]) {{
                real s = settings[k * DU + i];
                real l = clampr(Q_SAFE[k][i][0] - s, blo, bhi);
                real h = clampr(Q_SAFE[k][i][1] - s, blo, bhi);
                lo[i] = l > blo ? l : blo;
                hi[i] = h > l ? h : l;
                hi[i] = hi[i] < bhi ? hi[i] : bhi;
            }} else {{
                lo[i] = blo;
                hi[i] = bhi;
            }}
            lon[i] = lo[i] / Q_US[k][i];
            hin[i] = hi[i] / Q_US[k][i];
        }}
        for (i = 0; i < DX; ++i) xn[i] = x[k * DX + i] / Q_XS[k][i];
        box_qp(k, xn, lon, hin, un);
        for (i = 0; i < DU; ++i) u[k * DU + i] = clampr(un[i] * Q_US[k][i], lo[i], hi[i]);
    }}
}}
"""


def _core_gmr(m: ExportModel, real: str) -> str:
    a, meta = m.arrays, m.meta
    fn = _MATH[real]
    k, d_in, d_out = meta["k"], meta["d_in"], meta["d_out"]
    cov = ""
    if meta["covariance"]:
        cov = f"""
/* The conditional covariance of the mixture (the paper's Sigma_s): cov (N_OUT x N_OUT, row-major)
   = sum_k h_k (CC_k + (m_k - mean)(m_k - mean)'). Returns 0, or 1 for a non-finite input. */
unsigned {m.meta['name']}_covariance(const real x[N_IN_ARR], real cov[N_OUT * N_OUT])
{{
    real h[K], mk[K][DOUT], mean[DOUT];
    int c, i, j;
    for (i = 0; i < DIN; ++i) if (!isfinite(x[i])) return 1u;
    responsibilities(x, h, mk);
    for (i = 0; i < DOUT; ++i) {{
        mean[i] = 0;
        for (c = 0; c < K; ++c) mean[i] += h[c] * mk[c][i];
    }}
    for (i = 0; i < DOUT; ++i) for (j = 0; j < DOUT; ++j) {{
        real acc = 0;
        for (c = 0; c < K; ++c)
            acc += h[c] * (G_CC[c][i][j] + (mk[c][i] - mean[i]) * (mk[c][j] - mean[j]));
        cov[i * DOUT + j] = acc;
    }}
    return 0u;
}}
"""
    cc = _table("G_CC", a["CC"], real) if meta["covariance"] else ""
    return f"""\
#define K {k}
#define DIN {d_in}
#define DOUT {d_out}
/* Per component: input mean, inverse Cholesky factor of Sigma_II, regression coefficients
   A = Sigma_OI Sigma_II^-1, output mean, log prior - 1/2 log det(2 pi Sigma_II) (eq. 9-10). */
{_table("G_MI", a["MI"], real)}{_table("G_LINV", a["LINV"], real)}{_table("G_A", a["A"], real)}\
{_table("G_MO", a["MO"], real)}{_table("G_LN", a["LN"], real)}{cc}
static void responsibilities(const real *x, real h[K], real mk[K][DOUT])
{{
    real logh[K], top = -INFINITY, sum = 0;
    int c, i, j;
    for (c = 0; c < K; ++c) {{
        real diff[DIN], q = 0;
        for (j = 0; j < DIN; ++j) diff[j] = x[j] - G_MI[c][j];
        for (i = 0; i < DIN; ++i) {{
            real z = 0;
            for (j = 0; j < DIN; ++j) z += diff[j] * G_LINV[c][i][j];
            q += z * z;
        }}
        logh[c] = G_LN[c] - (real)0.5 * q;
        if (logh[c] > top) top = logh[c];
        for (i = 0; i < DOUT; ++i) {{
            real acc = 0;
            for (j = 0; j < DIN; ++j) acc += diff[j] * G_A[c][i][j];
            mk[c][i] = G_MO[c][i] + acc;
        }}
    }}
    for (c = 0; c < K; ++c) {{
        h[c] = {fn['exp']}(logh[c] - top);
        sum += h[c];
    }}
    for (c = 0; c < K; ++c) h[c] /= sum;
}}

/* The conditional expectation E[Y | X = x] (GMR). */
static void policy_core(const real *x, const real *settings, real *u)
{{
    real h[K], mk[K][DOUT];
    int c, i;
    (void)settings;
    responsibilities(x, h, mk);
    for (i = 0; i < DOUT; ++i) {{
        real acc = 0;
        for (c = 0; c < K; ++c) acc += h[c] * mk[c][i];
        u[i] = acc;
    }}
}}
{cov}"""


def _activation(act: str, real: str) -> str:
    fn = _MATH[real]
    if act == "relu":
        return "v > 0 ? v : (real)0"
    if act == "tanh":
        return f"{fn['tanh']}(v)"
    if act == "elu":
        return f"v > 0 ? v : {fn['expm1']}(v)"
    if act == "gelu":
        return f"(real)0.5 * v * ((real)1 + {fn['erf']}(v / {fn['sqrt']}((real)2)))"
    raise ValueError(f"unknown activation {act!r}")


def _core_mlp(m: ExportModel, real: str) -> str:
    a, layers = m.arrays, m.meta["layers"]
    width = max(max(i, o) for i, o in layers)
    tables = "".join(_table(f"M_W{n}", a[f"W{n}"], real) + _table(f"M_B{n}", a[f"B{n}"], real)
                     for n in range(len(layers)))
    tables += "".join(_table(f"M_{k}", a[k], real) for k in ("XM", "XSD", "YM", "YSD"))
    steps = []
    for n, (i, o) in enumerate(layers):
        last = n == len(layers) - 1
        act = "" if last else f"\n            v = {_activation(m.meta['activation'], real)};"
        steps.append(f"""\
    for (i = 0; i < {o}; ++i) {{
        real v = M_B{n}[i];
        for (j = 0; j < {i}; ++j) v += M_W{n}[i][j] * a[j];{act}
        b[i] = v;
    }}
    for (i = 0; i < {o}; ++i) a[i] = b[i];
""")
    body = "".join(steps)
    return f"""\
#define WIDTH {width}
/* Behaviour cloning: y = net((x - x_mean) / x_std) * y_std + y_mean; layers (out x in). */
{tables}
static void policy_core(const real *x, const real *settings, real *u)
{{
    real a[WIDTH], b[WIDTH];
    int i, j;
    (void)settings;
    for (i = 0; i < N_IN; ++i) a[i] = (x[i] - M_XM[i]) / M_XSD[i];
{body}    for (i = 0; i < N_OUT; ++i) u[i] = a[i] * M_YSD[i] + M_YM[i];
}}
"""


def _core_actor(m: ExportModel, real: str) -> str:
    a = m.arrays
    fn = _MATH[real]
    return f"""\
#define HID {m.meta['hidden']}
/* ADHDP actor: d~ = sigmoid(w2 . tanh(W1 (x / x_scale) + b1) + b2), and the width mapping
   d = d_min + (rho - d_min) d~ (eq. 13 with the floor d_min); A_DMAP = (d_min, rho). The
   operations and their order are those of the Python predict (learners.ADHDP._actor), so the two
   are bit-identical: keep them in step, and do not let the compiler contract a*b + c. */
{_table("A_W1", a["W1"], real)}{_table("A_B1", a["B1"], real)}{_table("A_W2", a["W2"], real)}\
{_table("A_B2", a["B2"], real)}{_table("A_XS", a["XS"], real)}{_table("A_DMAP", a["DMAP"], real)}
static void policy_core(const real *x, const real *settings, real *u)
{{
    real z = 0, p;
    int i, j;
    (void)settings;
    for (i = 0; i < HID; ++i) {{
        real v = A_B1[i];
        for (j = 0; j < N_IN; ++j) v += A_W1[i][j] * (x[j] / A_XS[j]);
        z += {fn['tanh']}(v) * A_W2[i];
    }}
    z += A_B2[0];
    z = z < (real)-60 ? (real)-60 : (z > (real)60 ? (real)60 : z);
    p = (real)1 / ((real)1 + {fn['exp']}(-z));
    u[0] = A_DMAP[0] + (A_DMAP[1] - A_DMAP[0]) * p;
}}
"""


def _core_constant(m: ExportModel, real: str) -> str:
    return f"""\
/* A Bayesian-optimisation session's recommendation (the GP posterior mean's optimum). */
{_table("C_REC", m.arrays["REC"], real)}
static void policy_core(const real *x, const real *settings, real *u)
{{
    int i;
    (void)x;
    (void)settings;
    for (i = 0; i < N_OUT; ++i) u[i] = C_REC[i];
}}
"""


_CORES = {"quadratic": _core_quadratic, "gmr": _core_gmr, "mlp": _core_mlp,
          "actor": _core_actor, "constant": _core_constant}


# --------------------------------------------------------------------------- the files


def c_sources(m: ExportModel, name: str, real: str = "double") -> CSources:
    """``NAME.h`` and ``NAME.c`` for ``m`` with ``real`` = ``"double"`` or ``"float"``."""
    if real not in _MATH:
        raise ValueError(f"real must be 'double' or 'float', got {real!r}")
    up = name.upper()
    env = m.envelope
    n_in, n_out = m.n_in, m.n_out
    m.meta["name"] = name
    cov_decl = ""
    if m.kind == "gmr" and m.meta.get("covariance"):
        cov_decl = (f"\n/* The conditional covariance (row-major {n_out} x {n_out}) at x; returns "
                    f"0, or 1 for a non-finite x. */\nunsigned {name}_covariance(const {name}_real "
                    f"x[{up}_N_IN_ARR], {name}_real cov[{up}_N_OUT * {up}_N_OUT]);\n")
    names_in = ", ".join(m.state_names) or "(none)"
    names_out = ", ".join(m.action_names)
    header = f"""\
/* {name}.h: the exported {m.learner} policy (gait export). C99, <math.h> only, no heap, no mutable
 * global state. See README.md beside this file.
 *
 * inputs  ({n_in}): {names_in}
 * outputs ({n_out}): {names_out}
 */
#ifndef {up}_H
#define {up}_H

#define {up}_N_IN {n_in}
#define {up}_N_IN_ARR {max(n_in, 1)}
#define {up}_N_OUT {n_out}
#define {up}_USES_SETTINGS {int(m.uses_settings)}
#define {up}_INCREMENT {int(env.mode == "increment")}

#define {up}_SHA256 {_string(m.sha256 or "none")}
#define {up}_LEARNER {_string(m.learner)}
#define {up}_VERSION {_string(m.toolkit_version)}
#define {up}_PROBLEM {_string(m.problem or "none")}
#define {up}_REAL {_string(real)}

#define {up}_FLAG_INPUT_NONFINITE {FLAG_INPUT_NONFINITE}u
#define {up}_FLAG_OUTPUT_NONFINITE {FLAG_OUTPUT_NONFINITE}u
#define {up}_FLAG_ACTION_BOUND {FLAG_ACTION_BOUND}u
#define {up}_FLAG_RATE_LIMIT {FLAG_RATE_LIMIT}u
#define {up}_FLAG_SAFE_RANGE {FLAG_SAFE_RANGE}u

typedef {real} {name}_real;

/* The caller-owned state: the settings in force (increment: s += u after each step; absolute:
   the last output) and the previous output for the absolute rate limit. */
typedef struct {{
    {name}_real settings[{up}_N_OUT];
    {name}_real last[{up}_N_OUT];
    int has_last;
    unsigned flags;
}} {name}_state;

/* The policy at x plus the clamps (safe range when settings are given, rate limit for
   increments, action bounds); settings may be NULL. A non-finite x or setting gives the safe
   output (increment: 0 = hold; absolute: the nominal setting) and {up}_FLAG_INPUT_NONFINITE. */
unsigned {name}_predict(const {name}_real x[{up}_N_IN_ARR], const {name}_real *settings,
                        {name}_real u[{up}_N_OUT]);

/* Start a session with the settings in force (NULL: the nominal / safe output). */
void {name}_init({name}_state *st, const {name}_real *settings);

/* One update: predict with the state's settings, the absolute rate limit against the previous
   output, then the state advances (settings += u, or = u). */
unsigned {name}_step({name}_state *st, const {name}_real x[{up}_N_IN_ARR],
                     {name}_real u[{up}_N_OUT]);

/* predict for n rows (x n x N_IN, settings n x N_OUT or NULL, u n x N_OUT, flags n or NULL). */
void {name}_predict_batch(long n, const {name}_real *x, const {name}_real *settings,
                          {name}_real *u, unsigned *flags);
{cov_decl}
#endif
"""
    env_tables = "".join([
        _flat_table("E_ALO", env.action_low, real), _flat_table("E_AHI", env.action_high, real),
        _flat_table("E_RATE", env.rate, real), _flat_table("E_SLO", env.safe_low, real),
        _flat_table("E_SHI", env.safe_high, real), _flat_table("E_SAFE", env.safe_output, real),
    ])
    core = _CORES[m.kind](m, real)
    inc = env.mode == "increment"
    minus = " - settings[i]" if inc else ""
    hold = "(real)0" if inc else "st->has_last ? st->last[i] : E_SAFE[i]"
    source = f"""\
/* {name}.c: generated by gait export from {m.learner} ({m.sha256 or 'an in-memory policy'}).
   Compile without floating-point contraction (gcc/clang: -ffp-contract=off; no -ffast-math), so
   that every a*b + c rounds twice, as in the Python policy the test vectors come from. */
#include <math.h>
#include "{name}.h"
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

typedef {name}_real real;
#define N_IN {n_in}
#define N_IN_ARR {max(n_in, 1)}
#define N_OUT {n_out}

/* The validated envelope (problem {m.problem or 'none'}, {env.mode}): action bounds, rate limit,
   safe range of the settings and the safe output of a non-finite input. */
{env_tables}
{core}
static unsigned envelope(const real *settings, real *u)
{{
    unsigned flags = 0u;
    int i;
    for (i = 0; i < N_OUT; ++i) if (!isfinite(u[i])) {{
        for (i = 0; i < N_OUT; ++i) u[i] = E_SAFE[i];
        return {up}_FLAG_OUTPUT_NONFINITE;
    }}
    for (i = 0; i < N_OUT; ++i) {{
        real v = u[i], w;
{"        if (settings != 0) {" if inc else "        {"}
            real lo = E_SLO[i]{minus}, hi = E_SHI[i]{minus};
            w = v > lo ? v : lo;
            w = w < hi ? w : hi;
            if (w != v) flags |= {up}_FLAG_SAFE_RANGE;
            v = w;
        }}
{"        w = v > -E_RATE[i] ? v : -E_RATE[i];" if inc else "        w = v;"}
{"        w = w < E_RATE[i] ? w : E_RATE[i];" if inc else ""}
        if (w != v) flags |= {up}_FLAG_RATE_LIMIT;
        v = w;
        w = v > E_ALO[i] ? v : E_ALO[i];
        w = w < E_AHI[i] ? w : E_AHI[i];
        if (w != v) flags |= {up}_FLAG_ACTION_BOUND;
        u[i] = w;
    }}
    (void)settings;
    return flags;
}}

unsigned {name}_predict(const real x[N_IN_ARR], const real *settings, real u[N_OUT])
{{
    int i;
    for (i = 0; i < N_IN; ++i) if (!isfinite(x[i])) {{
        for (i = 0; i < N_OUT; ++i) u[i] = E_SAFE[i];
        return {up}_FLAG_INPUT_NONFINITE;
    }}
    if (settings != 0) for (i = 0; i < N_OUT; ++i) if (!isfinite(settings[i])) {{
        for (i = 0; i < N_OUT; ++i) u[i] = E_SAFE[i];
        return {up}_FLAG_INPUT_NONFINITE;
    }}
    policy_core(x, settings, u);
    return envelope(settings, u);
}}

void {name}_init({name}_state *st, const real *settings)
{{
    int i;
    for (i = 0; i < N_OUT; ++i) {{
        st->settings[i] = settings != 0 ? settings[i] : E_SAFE[i];
        st->last[i] = st->settings[i];
    }}
    st->has_last = 0;
    st->flags = 0u;
}}

unsigned {name}_step({name}_state *st, const real x[N_IN_ARR], real u[N_OUT])
{{
    int i;
    unsigned flags = {name}_predict(x, st->settings, u);
    if (flags & ({up}_FLAG_INPUT_NONFINITE | {up}_FLAG_OUTPUT_NONFINITE)) {{
        for (i = 0; i < N_OUT; ++i) u[i] = {hold};
    }}
{"" if inc else f'''    else if (st->has_last) for (i = 0; i < N_OUT; ++i) {{
        real lo = st->last[i] - E_RATE[i], hi = st->last[i] + E_RATE[i];
        real w = u[i] > lo ? u[i] : lo;
        w = w < hi ? w : hi;
        if (w != u[i]) flags |= {up}_FLAG_RATE_LIMIT;
        w = w > E_ALO[i] ? w : E_ALO[i];
        u[i] = w < E_AHI[i] ? w : E_AHI[i];
    }}
'''}    for (i = 0; i < N_OUT; ++i) {{
        st->settings[i] = {"st->settings[i] + u[i]" if inc else "u[i]"};
        st->last[i] = u[i];
    }}
    st->has_last = 1;
    st->flags = flags;
    return flags;
}}

void {name}_predict_batch(long n, const real *x, const real *settings, real *u, unsigned *flags)
{{
    long r;
    for (r = 0; r < n; ++r) {{
        unsigned f = {name}_predict(x != 0 ? x + r * N_IN : x,
                                    settings != 0 ? settings + r * N_OUT : 0, u + r * N_OUT);
        if (flags != 0) flags[r] = f;
    }}
}}
"""
    return CSources(name, header, source)


def _rows_literal(rows: Iterable[Iterable[float]]) -> str:
    return ",\n".join("    {" + ", ".join(repr(float(v)) if math.isfinite(v) else "0.0"
                                           for v in row) + "}" for row in rows)


def test_vectors_header(name: str, x: NDArray[np.float64], settings: NDArray[np.float64] | None,
                        raw: NDArray[np.float64], expected: NDArray[np.float64]) -> str:
    """``test_vectors.h``: inputs (and settings in force), the Python policy's outputs ``raw``
    and the outputs after the envelope's clamps ``expected`` (what ``predict`` must return), as
    double literals (``repr``: round-trip exact)."""
    up = name.upper()
    n = x.shape[0]
    top = np.max(np.abs(expected), axis=0) if n else np.ones(expected.shape[1])
    scale = np.where(top > 0, top, 1.0)
    xi = x if x.shape[1] else np.zeros((n, 1))
    s_block = (f"#define {up}_TV_HAS_SETTINGS 1\nstatic const double {up}_TV_S[{n}]"
               f"[{settings.shape[1]}] = {{\n{_rows_literal(settings)}\n}};\n"
               if settings is not None else f"#define {up}_TV_HAS_SETTINGS 0\n")
    return f"""\
/* test_vectors.h: {n} inputs of the exported {name} and the Python policy's outputs (gait export).
 * {up}_TV_RAW: learners' predict; {up}_TV_U: after the envelope's clamps (what {name}_predict
 * returns). Doubles, round-trip exact. */
#ifndef {up}_TEST_VECTORS_H
#define {up}_TEST_VECTORS_H
#define {up}_TV_N {n}
static const double {up}_TV_X[{n}][{xi.shape[1]}] = {{
{_rows_literal(xi)}
}};
{s_block}static const double {up}_TV_RAW[{n}][{raw.shape[1]}] = {{
{_rows_literal(raw)}
}};
static const double {up}_TV_U[{n}][{expected.shape[1]}] = {{
{_rows_literal(expected)}
}};
static const double {up}_TV_SCALE[{expected.shape[1]}] = {{
    {', '.join(repr(float(v)) for v in scale)}
}};
#endif
"""


def test_main(name: str) -> str:
    """``NAME_test.c``: runs the test vectors and prints the largest relative error, each
    output's error divided by that output's largest magnitude over the vectors (``scale``: an
    output that is zero up to round-off is compared on its own scale, not on its round-off), and
    the largest pointwise relative error |c − python| / |python| for information; exits 1 when
    the first is above the tolerance given as argv[1] (default 1e-12) or when the non-finite path
    does not flag."""
    up = name.upper()
    return f"""\
/* {name}_test.c: the test vectors against {name}_predict (gait export). Build:
 *   cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -ffp-contract=off
 *      {name}.c {name}_test.c -lm -o {name}_test
 * Run: ./{name}_test [tolerance]  (prints the max relative error; exit 1 above tolerance). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"
#include "test_vectors.h"

int main(int argc, char **argv)
{{
    double tol = argc > 1 ? atof(argv[1]) : 1e-12, worst = 0, worst_point = 0;
    int r, i, bad = 0;
    {name}_real x[{up}_N_IN_ARR], u[{up}_N_OUT], s[{up}_N_OUT];
    for (r = 0; r < {up}_TV_N; ++r) {{
        unsigned f;
        for (i = 0; i < {up}_N_IN_ARR; ++i) x[i] = ({name}_real){up}_TV_X[r][i];
#if {up}_TV_HAS_SETTINGS
        for (i = 0; i < {up}_N_OUT; ++i) s[i] = ({name}_real){up}_TV_S[r][i];
        f = {name}_predict(x, s, u);
#else
        (void)s;
        f = {name}_predict(x, 0, u);
#endif
        if (f & ({up}_FLAG_INPUT_NONFINITE | {up}_FLAG_OUTPUT_NONFINITE)) bad = 1;
        for (i = 0; i < {up}_N_OUT; ++i) {{
            double want = {up}_TV_U[r][i], got = (double)u[i];
            double err = fabs(got - want) / {up}_TV_SCALE[i];
            double pointwise = want != 0 ? fabs(got - want) / fabs(want) : fabs(got);
            if (!(err <= worst)) worst = err;
            if (!(pointwise <= worst_point)) worst_point = pointwise;
        }}
    }}
    x[0] = ({name}_real)NAN;
    if ({up}_N_IN > 0 && !({name}_predict(x, 0, u) & {up}_FLAG_INPUT_NONFINITE)) bad = 1;
    printf("%s %d vectors, max relative error %.3g (pointwise %.3g)%s\\n", {up}_LEARNER,
           {up}_TV_N, worst, worst_point, bad ? " (a flag was wrong)" : "");
    return (worst <= tol && !bad) ? 0 : 1;
}}
"""

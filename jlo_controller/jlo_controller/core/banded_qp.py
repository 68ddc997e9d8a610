"""A banded primal-dual interior-point QP for the floor's windows. Pure numpy + numba.

The free positions x_0..x_{n-1} sit in an extended sequence z = [h_2, h_1, x_0 .. x_{n-1}, t_0, t_1]
(h = the two known positions before the window; t = optional pinned positions after it). Every
first and second difference of z that involves a free position is a two-sided constraint row
|a'x + c| <= L (the velocity and acceleration limits of :mod:`.bounds`). A row touches at most 3
neighbouring positions, so the Newton matrix H + A' W A of the interior-point method is banded
(bandwidth 2): O(n) per iteration. :func:`.bounds.gauss_newton` solves one such QP per step.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def difference_rows(n: int, h2: float, h1: float, t0: float, t1: float, n_tail: int, vdt: float, adt: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    ne = n + 2 + n_tail
    z = np.zeros(ne)
    var = np.full(ne, -1, dtype=np.int64)
    z[0] = h2
    z[1] = h1
    for i in range(n):
        var[2 + i] = i
    if n_tail >= 1:
        z[2 + n] = t0
    if n_tail >= 2:
        z[3 + n] = t1
    m_max = 2 * ne
    cols = np.full((m_max, 3), -1, dtype=np.int64)
    coef = np.zeros((m_max, 3))
    const = np.zeros(m_max)
    lim = np.zeros(m_max)
    m = 0
    for order in range(1, 3):
        for j in range(order, ne):
            if order == 1:
                idx = (j - 1, j, -1)
                cf = (-1.0, 1.0, 0.0)
            else:
                idx = (j - 2, j - 1, j)
                cf = (1.0, -2.0, 1.0)
            any_var = False
            for t in range(order + 1):
                if var[idx[t]] >= 0:
                    any_var = True
            if not any_var:
                continue
            for t in range(order + 1):
                if var[idx[t]] >= 0:
                    cols[m, t] = var[idx[t]]
                    coef[m, t] = cf[t]
                else:
                    const[m] += cf[t] * z[idx[t]]
            lim[m] = vdt if order == 1 else adt
            m += 1
    return cols[:m], coef[:m], const[:m], lim[:m]


@njit(cache=True)
def _apply(cols: np.ndarray, coef: np.ndarray, const: np.ndarray, x: np.ndarray) -> np.ndarray:
    y = const.copy()
    for r in range(cols.shape[0]):
        for t in range(3):
            c = cols[r, t]
            if c >= 0:
                y[r] += coef[r, t] * x[c]
    return y


@njit(cache=True)
def _apply_t(cols: np.ndarray, coef: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n)
    for r in range(cols.shape[0]):
        for t in range(3):
            c = cols[r, t]
            if c >= 0:
                out[c] += coef[r, t] * w[r]
    return out


@njit(cache=True, error_model="numpy")
def _band_solve(h: np.ndarray, cols: np.ndarray, coef: np.ndarray, w: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve (diag(h) + A' diag(w) A) d = rhs by a banded LDL' factorization (bandwidth 2)."""
    n = h.shape[0]
    b = np.zeros((n, 3))  # b[i, d] = M[i, i + d]
    for i in range(n):
        b[i, 0] = h[i]
    for r in range(cols.shape[0]):
        for s in range(3):
            ci = cols[r, s]
            if ci < 0:
                continue
            for t in range(3):
                ck = cols[r, t]
                if ck < ci:
                    continue
                b[ci, ck - ci] += w[r] * coef[r, s] * coef[r, t]
    # LDL': L unit lower with two sub-diagonals
    dg = np.zeros(n)
    l1 = np.zeros(n)  # L[i, i-1]
    l2 = np.zeros(n)  # L[i, i-2]
    for i in range(n):
        if i >= 2:
            l2[i] = b[i - 2, 2] / dg[i - 2]
        if i >= 1:
            v = b[i - 1, 1]
            if i >= 2:
                v -= l2[i] * dg[i - 2] * l1[i - 1]
            l1[i] = v / dg[i - 1]
        d = b[i, 0]
        if i >= 1:
            d -= l1[i] * l1[i] * dg[i - 1]
        if i >= 2:
            d -= l2[i] * l2[i] * dg[i - 2]
        dg[i] = d
    y = rhs.copy()
    for i in range(n):
        if i >= 1:
            y[i] -= l1[i] * y[i - 1]
        if i >= 2:
            y[i] -= l2[i] * y[i - 2]
    for i in range(n):
        y[i] /= dg[i]
    for i in range(n - 1, -1, -1):
        if i + 1 < n:
            y[i] -= l1[i + 1] * y[i + 1]
        if i + 2 < n:
            y[i] -= l2[i + 2] * y[i + 2]
    return y


@njit(cache=True)
def _max_step(v: np.ndarray, dv: np.ndarray) -> float:
    a = 1.0
    for i in range(v.shape[0]):
        if dv[i] < 0.0:
            s = -v[i] / dv[i]
            if s < a:
                a = s
    return a


@njit(cache=True, error_model="numpy")
def qp_solve(h: np.ndarray, g: np.ndarray, x0: np.ndarray, cols: np.ndarray, coef: np.ndarray,
             const: np.ndarray, lim: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, int]:
    """min 0.5 sum h x^2 + g'x  s.t. |A x + c| <= lim (Mehrotra predictor-corrector). Returns
    (x, iterations); -2: not converged to ``tol`` but feasible (within 1e-9), -1: failed."""
    n = h.shape[0]
    m = cols.shape[0]
    x = x0.copy()
    y = _apply(cols, coef, const, x)
    sp_ = np.empty(m)
    sm = np.empty(m)
    for r in range(m):
        sp_[r] = max(lim[r] - y[r], 0.1 * lim[r])
        sm[r] = max(lim[r] + y[r], 0.1 * lim[r])
    gscale = 1.0
    for i in range(n):
        gscale = max(gscale, abs(g[i]), abs(h[i] * x[i]))
    lp = np.full(m, gscale)
    lm = np.full(m, gscale)
    best = x.copy()
    for it in range(max_iter):
        y = _apply(cols, coef, const, x)
        rd = h * x + g + _apply_t(cols, coef, lp - lm, n)
        rpp = sp_ - lim + y
        rpm = sm - lim - y
        mu = (np.dot(sp_, lp) + np.dot(sm, lm)) / (2.0 * max(m, 1))
        if (np.max(np.abs(rd)) <= tol * gscale and (m == 0 or (np.max(np.abs(rpp)) <= tol and
                                                                np.max(np.abs(rpm)) <= tol))
                and mu <= tol * gscale * 1e-3):
            return x, it
        w = lp / sp_ + lm / sm
        # predictor (affine scaling)
        rcp = sp_ * lp
        rcm = sm * lm
        q = (-rcp + lp * rpp) / sp_ + (rcm - lm * rpm) / sm
        dx = _band_solve(h, cols, coef, w, -rd - _apply_t(cols, coef, q, n))
        adx = _apply(cols, coef, np.zeros(m), dx)
        dsp = -adx - rpp
        dsm = adx - rpm
        dlp = (-rcp - lp * dsp) / sp_
        dlm = (-rcm - lm * dsm) / sm
        a = min(_max_step(sp_, dsp), _max_step(sm, dsm), _max_step(lp, dlp), _max_step(lm, dlm))
        mu_aff = (np.dot(sp_ + a * dsp, lp + a * dlp) + np.dot(sm + a * dsm, lm + a * dlm)) / (2.0 * max(m, 1))
        sigma = (mu_aff / mu) ** 3 if mu > 0.0 else 0.0
        # corrector
        rcp = sp_ * lp + dsp * dlp - sigma * mu
        rcm = sm * lm + dsm * dlm - sigma * mu
        q = (-rcp + lp * rpp) / sp_ + (rcm - lm * rpm) / sm
        dx = _band_solve(h, cols, coef, w, -rd - _apply_t(cols, coef, q, n))
        adx = _apply(cols, coef, np.zeros(m), dx)
        dsp = -adx - rpp
        dsm = adx - rpm
        dlp = (-rcp - lp * dsp) / sp_
        dlm = (-rcm - lm * dsm) / sm
        a = 0.99 * min(_max_step(sp_, dsp), _max_step(sm, dsm), _max_step(lp, dlp), _max_step(lm, dlm))
        if not (a > 1e-12 and np.all(np.isfinite(dx))):
            break  # stalled: converged as far as the arithmetic allows, or broken down
        x += a * dx
        sp_ += a * dsp
        sm += a * dsm
        lp += a * dlp
        lm += a * dlm
        best[:] = x
    # not converged to tol: accept the last iterate if it is feasible (-2), else fail (-1)
    y = _apply(cols, coef, const, best)
    for r in range(m):
        if abs(y[r]) > lim[r] * (1.0 + 1e-9) + 1e-15:
            return best, -1
    return best, -2

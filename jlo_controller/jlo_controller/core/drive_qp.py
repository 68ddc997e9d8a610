"""The convex QP of one Gauss-Newton step of the command-space plan (:mod:`.preview_drive`): the drive's
velocity commands over the window, the motion they give through the zero-order-held drive model of
Eq. 3.4 (s_{k+1} = A s_k + B u_k), and the drive's limits as rows |c's_k + d u_k| <= L at every cycle.
Pure (numpy + numba; never rclpy).

    min 0.5 sum (hq_k th_{k+1}^2 + hu_k u_k^2) + gq_k th_{k+1} + gu_k u_k   s.t. |c's_k + d u_k| <= L

solved by a primal-dual interior-point method (Mehrotra predictor-corrector, as :mod:`.banded_qp`)
whose Newton systems are solved by a Riccati recursion over the cycles (the linear dynamics as
constraints: O(n) per iteration, 3 x 3 matrices).
"""

from __future__ import annotations

import numpy as np
from numba import njit


# The helpers write into arrays the caller owns (one set per QP solve, none per iteration or cycle).
@njit(cache=True, nogil=True)
def _simulate_into(u: np.ndarray, s0: np.ndarray, a: np.ndarray, b: np.ndarray, s: np.ndarray) -> None:
    """States s_0 .. s_n of the commands u into ``s`` [n+1 x 3] (s_0 given)."""
    n = u.shape[0]
    s[0, 0], s[0, 1], s[0, 2] = s0[0], s0[1], s0[2]
    for k in range(n):
        for i in range(3):
            s[k + 1, i] = a[i, 0] * s[k, 0] + a[i, 1] * s[k, 1] + a[i, 2] * s[k, 2] + b[i] * u[k]


@njit(cache=True, nogil=True)
def _simulate(u: np.ndarray, s0: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """States s_0 .. s_n of the commands u (s_0 given)."""
    s = np.empty((u.shape[0] + 1, 3))
    _simulate_into(u, s0, a, b, s)
    return s


@njit(cache=True, nogil=True)
def _rows_into(s: np.ndarray, u: np.ndarray, c: np.ndarray, d: np.ndarray, y: np.ndarray) -> None:
    """y[k, r] = c_r's_k + d_r u_k."""
    n = u.shape[0]
    m = d.shape[0]
    for k in range(n):
        for r in range(m):
            y[k, r] = c[r, 0] * s[k, 0] + c[r, 1] * s[k, 1] + c[r, 2] * s[k, 2] + d[r] * u[k]


@njit(cache=True, nogil=True)
def _stage_grad_into(s: np.ndarray, u: np.ndarray, hq: np.ndarray, gq: np.ndarray, hu: np.ndarray, gu: np.ndarray,
                     v: np.ndarray, c: np.ndarray, d: np.ndarray, g_s: np.ndarray, g_u: np.ndarray) -> None:
    """Stage gradients of f + sum v_kr row_kr: g_s [n+1 x 3], g_u [n]."""
    n = u.shape[0]
    m = d.shape[0]
    for i in range(3):
        g_s[0, i] = 0.0
    for k in range(n):
        g_s[k + 1, 0] = hq[k] * s[k + 1, 0] + gq[k]
        g_s[k + 1, 1] = 0.0
        g_s[k + 1, 2] = 0.0
        acc = hu[k] * u[k] + gu[k]
        for r in range(m):
            w = v[k, r]
            if k > 0:
                g_s[k, 0] += c[r, 0] * w
                g_s[k, 1] += c[r, 1] * w
                g_s[k, 2] += c[r, 2] * w
            acc += d[r] * w
        g_u[k] = acc


@njit(cache=True, nogil=True)
def _reduce_into(gs: np.ndarray, gu: np.ndarray, a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """The gradient in the commands of a function with gradient gs[k] in s_k (k >= 1) and gu[k] in u_k
    (the adjoint of the dynamics) into ``out`` [n]."""
    n = gu.shape[0]
    l0, l1, l2 = gs[n, 0], gs[n, 1], gs[n, 2]
    for k in range(n - 1, -1, -1):
        out[k] = gu[k] + b[0] * l0 + b[1] * l1 + b[2] * l2
        if k > 0:
            n0 = gs[k, 0] + a[0, 0] * l0 + a[1, 0] * l1 + a[2, 0] * l2
            n1 = gs[k, 1] + a[0, 1] * l0 + a[1, 1] * l1 + a[2, 1] * l2
            n2 = gs[k, 2] + a[0, 2] * l0 + a[1, 2] * l1 + a[2, 2] * l2
            l0, l1, l2 = n0, n1, n2


@njit(cache=True, nogil=True)
def _riccati_factor(hq: np.ndarray, hu: np.ndarray, w: np.ndarray, c: np.ndarray, d: np.ndarray, a: np.ndarray,
                    b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The backward Riccati recursion of the Newton matrix H + G'WG (the dynamics as constraints, ds_0 = 0):
    per cycle r_us,k = S_k + A'P_{k+1}B and r_uu,k = R_k + B'P_{k+1}B, with P_k = Q_k + A'P_{k+1}A - r_us r_us'/r_uu.
    Depends on the weights only, so an interior-point iteration factors once for its predictor and its
    corrector (:func:`_riccati_solve`). Scalar loops over the 3 x 3 matrices: no allocation per cycle."""
    n = hu.shape[0]
    m = d.shape[0]
    rus_all = np.empty((n, 3))
    ruu_all = np.empty(n)
    p00 = hq[n - 1]
    p01 = p02 = p11 = p12 = p22 = 0.0
    a00, a01, a02 = a[0, 0], a[0, 1], a[0, 2]
    a10, a11, a12 = a[1, 0], a[1, 1], a[1, 2]
    a20, a21, a22 = a[2, 0], a[2, 1], a[2, 2]
    b0, b1, b2 = b[0], b[1], b[2]
    for k in range(n - 1, -1, -1):
        ruu = hu[k]
        s0 = s1 = s2 = 0.0
        q00 = q01 = q02 = q11 = q12 = q22 = 0.0
        for r in range(m):
            wr = w[k, r]
            dr = d[r]
            wd = wr * dr
            ruu += wd * dr
            if k > 0:
                c0, c1, c2 = c[r, 0], c[r, 1], c[r, 2]
                s0 += wd * c0
                s1 += wd * c1
                s2 += wd * c2
                wc0, wc1 = wr * c0, wr * c1
                q00 += wc0 * c0
                q01 += wc0 * c1
                q02 += wc0 * c2
                q11 += wc1 * c1
                q12 += wc1 * c2
                q22 += wr * c2 * c2
        # pb = P b
        pb0 = p00 * b0 + p01 * b1 + p02 * b2
        pb1 = p01 * b0 + p11 * b1 + p12 * b2
        pb2 = p02 * b0 + p12 * b1 + p22 * b2
        ruu += b0 * pb0 + b1 * pb1 + b2 * pb2
        # rus = S + A' P b
        r0 = s0 + a00 * pb0 + a10 * pb1 + a20 * pb2
        r1 = s1 + a01 * pb0 + a11 * pb1 + a21 * pb2
        r2 = s2 + a02 * pb0 + a12 * pb1 + a22 * pb2
        rus_all[k, 0], rus_all[k, 1], rus_all[k, 2] = r0, r1, r2
        ruu_all[k] = ruu
        if k > 0:
            q00 += hq[k - 1]
            # pa = P A (column j of A through P), then A' P A
            pa00 = p00 * a00 + p01 * a10 + p02 * a20
            pa01 = p00 * a01 + p01 * a11 + p02 * a21
            pa02 = p00 * a02 + p01 * a12 + p02 * a22
            pa10 = p01 * a00 + p11 * a10 + p12 * a20
            pa11 = p01 * a01 + p11 * a11 + p12 * a21
            pa12 = p01 * a02 + p11 * a12 + p12 * a22
            pa20 = p02 * a00 + p12 * a10 + p22 * a20
            pa21 = p02 * a01 + p12 * a11 + p22 * a21
            pa22 = p02 * a02 + p12 * a12 + p22 * a22
            inv = 1.0 / ruu
            p00 = q00 + a00 * pa00 + a10 * pa10 + a20 * pa20 - r0 * r0 * inv
            p01 = q01 + a00 * pa01 + a10 * pa11 + a20 * pa21 - r0 * r1 * inv
            p02 = q02 + a00 * pa02 + a10 * pa12 + a20 * pa22 - r0 * r2 * inv
            p11 = q11 + a01 * pa01 + a11 * pa11 + a21 * pa21 - r1 * r1 * inv
            p12 = q12 + a01 * pa02 + a11 * pa12 + a21 * pa22 - r1 * r2 * inv
            p22 = q22 + a02 * pa02 + a12 * pa12 + a22 * pa22 - r2 * r2 * inv
    return rus_all, ruu_all


@njit(cache=True, nogil=True)
def _riccati_solve(rus: np.ndarray, ruu: np.ndarray, gs: np.ndarray, gu: np.ndarray, a: np.ndarray,
                   b: np.ndarray) -> np.ndarray:
    """The commands' step du minimizing 0.5 du'(H + G'WG)du + grad'du (grad given by stage, ds_0 = 0) from
    the factor of :func:`_riccati_factor`: the backward pass of the gradient and the forward pass."""
    n = gu.shape[0]
    kf = np.empty(n)
    v0, v1, v2 = gs[n, 0], gs[n, 1], gs[n, 2]
    for k in range(n - 1, -1, -1):
        ru = gu[k] + b[0] * v0 + b[1] * v1 + b[2] * v2
        kf[k] = -ru / ruu[k]
        if k > 0:
            f = ru / ruu[k]
            n0 = gs[k, 0] + a[0, 0] * v0 + a[1, 0] * v1 + a[2, 0] * v2 - rus[k, 0] * f
            n1 = gs[k, 1] + a[0, 1] * v0 + a[1, 1] * v1 + a[2, 1] * v2 - rus[k, 1] * f
            n2 = gs[k, 2] + a[0, 2] * v0 + a[1, 2] * v1 + a[2, 2] * v2 - rus[k, 2] * f
            v0, v1, v2 = n0, n1, n2
    du = np.empty(n)
    d0 = d1 = d2 = 0.0
    for k in range(n):
        x = kf[k] - (rus[k, 0] * d0 + rus[k, 1] * d1 + rus[k, 2] * d2) / ruu[k]
        du[k] = x
        n0 = a[0, 0] * d0 + a[0, 1] * d1 + a[0, 2] * d2 + b[0] * x
        n1 = a[1, 0] * d0 + a[1, 1] * d1 + a[1, 2] * d2 + b[1] * x
        n2 = a[2, 0] * d0 + a[2, 1] * d1 + a[2, 2] * d2 + b[2] * x
        d0, d1, d2 = n0, n1, n2
    return du


@njit(cache=True, nogil=True)
def drive_qp(hq: np.ndarray, gq: np.ndarray, hu: np.ndarray, gu: np.ndarray, u0: np.ndarray, s0: np.ndarray,
             a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, lim: np.ndarray, tol: float,
             max_iter: int) -> tuple[np.ndarray, int]:
    """min 0.5 sum (hq_k th_{k+1}^2 + hu_k u_k^2) + gq_k th_{k+1} + gu_k u_k over the commands u, the
    states th = theta_m of s_{k+1} = A s_k + B u_k, s.t. |c's_k + d u_k| <= L at every cycle (Mehrotra
    predictor-corrector, Riccati Newton steps: one factor per iteration for both). Returns (u,
    iterations); -2: not converged to ``tol`` but feasible, -1: failed (as :func:`.banded_qp.qp_solve`).
    The element-wise work is fused into loops over preallocated arrays (no temporaries per iteration)."""
    n = u0.shape[0]
    m = d.shape[0]
    nm2 = 2.0 * n * m
    u = u0.copy()
    s = np.empty((n + 1, 3))
    y = np.empty((n, m))
    sp = np.empty((n, m))
    sm = np.empty((n, m))
    lp = np.empty((n, m))
    lm = np.empty((n, m))
    rpp = np.empty((n, m))
    rpm = np.empty((n, m))
    w = np.empty((n, m))
    v = np.zeros((n, m))
    rcp = np.empty((n, m))
    rcm = np.empty((n, m))
    dsp = np.zeros((n, m))
    dsm = np.zeros((n, m))
    dlp = np.zeros((n, m))
    dlm = np.zeros((n, m))
    g_s = np.empty((n + 1, 3))
    g_u = np.empty(n)
    rd = np.empty(n)
    ds = np.empty((n + 1, 3))
    zs = np.zeros(3)
    lim_max = 0.0
    for r in range(m):
        lim_max = max(lim_max, lim[r])
    _simulate_into(u, s0, a, b, s)
    _rows_into(s, u, c, d, y)
    for k in range(n):
        for r in range(m):
            sp[k, r] = max(lim[r] - y[k, r], 0.1 * lim[r])
            sm[k, r] = max(lim[r] + y[k, r], 0.1 * lim[r])
    _stage_grad_into(s, u, hq, gq, hu, gu, v, c, d, g_s, g_u)
    _reduce_into(g_s, g_u, a, b, rd)
    gscale = 1.0
    for k in range(n):
        gscale = max(gscale, abs(rd[k]))
    for k in range(n):
        for r in range(m):
            lp[k, r] = gscale
            lm[k, r] = gscale
    best = u.copy()
    for it in range(max_iter):
        _simulate_into(u, s0, a, b, s)
        _rows_into(s, u, c, d, y)
        sum_c = 0.0
        r_p = 0.0
        for k in range(n):
            for r in range(m):
                v[k, r] = lp[k, r] - lm[k, r]
                e_p = sp[k, r] - lim[r] + y[k, r]
                e_m = sm[k, r] - lim[r] - y[k, r]
                rpp[k, r] = e_p
                rpm[k, r] = e_m
                r_p = max(r_p, abs(e_p), abs(e_m))
                sum_c += sp[k, r] * lp[k, r] + sm[k, r] * lm[k, r]
                w[k, r] = lp[k, r] / sp[k, r] + lm[k, r] / sm[k, r]
        _stage_grad_into(s, u, hq, gq, hu, gu, v, c, d, g_s, g_u)
        _reduce_into(g_s, g_u, a, b, rd)
        r_d = 0.0
        for k in range(n):
            r_d = max(r_d, abs(rd[k]))
        mu = sum_c / nm2
        if r_d <= tol * gscale and r_p <= tol * lim_max and mu <= tol * gscale * 1e-3:
            return u, it
        rus, ruu = _riccati_factor(hq, hu, w, c, d, a, b)  # one factor for the predictor and the corrector
        dx = np.zeros(n)
        sigma = 0.0
        st = 1.0
        for phase in range(2):
            for k in range(n):
                for r in range(m):
                    if phase == 0:
                        cp = sp[k, r] * lp[k, r]
                        cm = sm[k, r] * lm[k, r]
                    else:
                        cp = sp[k, r] * lp[k, r] + dsp[k, r] * dlp[k, r] - sigma * mu
                        cm = sm[k, r] * lm[k, r] + dsm[k, r] * dlm[k, r] - sigma * mu
                    rcp[k, r] = cp
                    rcm[k, r] = cm
                    qv = (-cp + lp[k, r] * rpp[k, r]) / sp[k, r] + (cm - lm[k, r] * rpm[k, r]) / sm[k, r]
                    v[k, r] = lp[k, r] - lm[k, r] + qv
            # the Newton step's gradient by stage: f's gradient + rows' (lp - lm + q)
            _stage_grad_into(s, u, hq, gq, hu, gu, v, c, d, g_s, g_u)
            dx = _riccati_solve(rus, ruu, g_s, g_u, a, b)
            _simulate_into(dx, zs, a, b, ds)
            st = 1.0
            for k in range(n):
                for r in range(m):
                    adx = c[r, 0] * ds[k, 0] + c[r, 1] * ds[k, 1] + c[r, 2] * ds[k, 2] + d[r] * dx[k]
                    e_sp = -adx - rpp[k, r]
                    e_sm = adx - rpm[k, r]
                    e_lp = (-rcp[k, r] - lp[k, r] * e_sp) / sp[k, r]
                    e_lm = (-rcm[k, r] - lm[k, r] * e_sm) / sm[k, r]
                    dsp[k, r] = e_sp
                    dsm[k, r] = e_sm
                    dlp[k, r] = e_lp
                    dlm[k, r] = e_lm
                    if e_sp < 0.0:
                        st = min(st, -sp[k, r] / e_sp)
                    if e_sm < 0.0:
                        st = min(st, -sm[k, r] / e_sm)
                    if e_lp < 0.0:
                        st = min(st, -lp[k, r] / e_lp)
                    if e_lm < 0.0:
                        st = min(st, -lm[k, r] / e_lm)
            if phase == 0:
                acc = 0.0
                for k in range(n):
                    for r in range(m):
                        acc += ((sp[k, r] + st * dsp[k, r]) * (lp[k, r] + st * dlp[k, r])
                                + (sm[k, r] + st * dsm[k, r]) * (lm[k, r] + st * dlm[k, r]))
                mu_aff = acc / nm2
                sigma = (mu_aff / mu) ** 3 if mu > 0.0 else 0.0
        st *= 0.99
        if not (st > 1e-12 and np.all(np.isfinite(dx))):
            break
        for k in range(n):
            u[k] += st * dx[k]
            for r in range(m):
                sp[k, r] += st * dsp[k, r]
                sm[k, r] += st * dsm[k, r]
                lp[k, r] += st * dlp[k, r]
                lm[k, r] += st * dlm[k, r]
        best[:] = u
    _simulate_into(best, s0, a, b, s)
    _rows_into(s, best, c, d, y)
    for k in range(n):
        for r in range(m):
            if abs(y[k, r]) > lim[r] * (1.0 + 1e-9) + 1e-12:
                return best, -1
    return best, -2

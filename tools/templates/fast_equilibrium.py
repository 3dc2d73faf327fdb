"""Compiled Newton for the static grasp (docs/model.md §8): numba kernels.

The same mathematics as :meth:`EquilibriumSolver.residual_and_jacobian`
(the readable reference in :mod:`soft_gripper.core.equilibrium`), written as
scalar straight-line code on preallocated arrays, and the same damped
Newton as ``EquilibriumSolver._newton`` including its stopping rules and the
stability classification of ``_classify`` — so that a warm-started solve is
one compiled call instead of ~40 small numpy calls per iteration.

Self-contained on purpose: numba's ``cache=True`` does not track jitted code
inlined from other modules, so nothing here calls jitted code elsewhere (a
change of this file invalidates its own cache).  That is why this module is
generated: ``tools/gen_fast_kernels.py`` writes it from the template
``tools/templates/fast_equilibrium.py`` (the Newton, hand-written) with the
source of the fingertip law (``soft_gripper/core/fingertip.py``,
``COMPILED_LAW``) and of the kernels' LU (``soft_gripper/core/_fast_common.py``)
copied in, so a change of either changes this file.

Parameter vector ``Q`` (:func:`soft_gripper.core.equilibrium._fast_params`)::

    [L, d_fi, W_fi, a, W_obj/2, E, sigma, kappa1, kappa2, m g (0 without
     gravity), has_dt (0/1), radial (0/1), neutral_rtol, residual_tol,
     step_tol, max_iterations]

Output vector ``ex`` (length :data:`NEX`) for the final iterate::

    0:2 dn, 2:4 dt, 4:6 theta_p, 6:8 dU/ddn, 8:10 dU/ddt,
    10:19 Hessian (3×3, of the Lagrangian in the KKT case), 19:25 PhiR (2×3),
    25:28 eigenvalues (3, or 1 used without d_t), 28 kind code
    (0 minimum, 1 saddle, 2 maximum, 3 neutral, -1 not classified)
"""
import math

import numpy as np
from numba import njit

# @@FINGERTIP_LAW@@

# @@LU@@

NEX = 30
KINDS = ("minimum", "saddle", "maximum", "neutral")


@njit(cache=True, error_model="numpy")
def eq_eval(th1, th2, z, Q, F, J, ex):
    """Residual F and Jacobian J of the stationarity system at z; fills ex[0:25].

    ``z`` has 3 entries with d_t (F: 3, J: 3×3), 5 without (KKT: 5, 5×5).
    Returns max|F|.
    """
    return _eval_into(
        th1, th2, z, Q, F, J, ex, np.empty((4, 3)), np.empty(3), np.empty((2, 3, 3)), True)


@njit(cache=True, error_model="numpy")
def _eval_into(th1, th2, z, Q, F, J, ex, ph, g, H, full):
    """:func:`eq_eval` with its work arrays passed in (``ph`` (4, 3), ``g`` (3,), ``H``
    (2, 3, 3), overwritten): a Newton iteration allocates nothing (an allocation costs
    about a sixth of an evaluation, and a failing Newton makes ~900 of them).

    Each fingertip's part of the Hessian is summed in ``H[i]`` and the two parts are
    added once at the end (as each gradient entry adds one term per tip): swapping the
    fingers (θ1 ↔ θ2, the mirror x → −x, θ → −θ) then swaps two addends, which IEEE
    addition does exactly, so the mirrored evaluation is the mirror to the bit and a map
    is mirror symmetric exactly (a shared running sum took the tips' terms in the other
    order there, and 60 damped Newton iterations far from a root amplified its last bits
    into a saddle found on one side of the map and not on the other).

    ``full`` False: the residual F and max|F| only (J and ``ex`` not filled; the
    backtracking's trial points), by the same operations as with ``full``: the same bits.
    """
    L, dfi, W, a, w, E = Q[0], Q[1], Q[2], Q[3], Q[4], Q[5]
    sigma, kap1, kap2, mg = Q[6], Q[7], Q[8], Q[9]
    has_dt = Q[10] != 0.0
    radial = Q[11] != 0.0
    x, y, th = z[0], z[1], z[2]
    c, s = math.cos(th), math.sin(th)
    c1, s1 = math.cos(th1), math.sin(th1)
    c2, s2 = math.cos(th2), math.sin(th2)
    O1x, O1y = W - L * s1 - dfi * c1, L * c1 - dfi * s1
    O2x, O2y = -W + L * s2 + dfi * c2, L * c2 - dfi * s2
    p1x, p1y = O1x - x, O1y - y
    p2x, p2y = x - O2x, y - O2y
    P1e, P1t = p1x * c + p1y * s, -p1x * s + p1y * c
    P2e, P2t = p2x * c + p2y * s, -p2x * s + p2y * c
    thp1, thp2 = th1 - th, th2 + th
    C0 = P1e - a - w
    C1 = P2e - a - w
    C2 = -P1t + a * thp1 - kap1
    C3 = P2t + a * thp2 - kap2
    # pose columns of Phi, rows C1H, C2H, R1, R2
    ph[0, 0], ph[0, 1], ph[0, 2] = -c, -s, P1t
    ph[1, 0], ph[1, 1], ph[1, 2] = c, s, P2t
    ph[2, 0], ph[2, 1], ph[2, 2] = -s, c, P1e - a
    ph[3, 0], ph[3, 1], ph[3, 2] = -s, c, a - P2e
    # pose Hessians: (xθ, yθ, θθ) entries of C1H, C2H, R1, R2
    hx = (s, -s, -c, -c)
    hy = (-c, c, -s, -s)
    htt = (-P1e, -P2e, P1t, -P2t)
    dn = (-C0, -C1)
    dt = (-C2, -C3) if has_dt else (0.0, 0.0)
    thp = (thp1, thp2)
    g[:] = 0.0
    H[:, :, :] = 0.0
    k = math.pi * E
    for i in range(2):
        d = dn[i]
        on = 1.0 if d > 0 else 0.0
        dp = d * on
        dti = dt[i]
        if radial:
            g_d = radial_gradient_law(dp, k)
            g_t = 0.0
            g_th = 0.0
            h_dd = radial_hessian_law(dp, k)
            h_dt = 0.0
            h_dth = 0.0
            h_tt = 0.0
            h_tth = 0.0
            h_thth = 0.0
        else:
            cc = math.cos(thp[i])
            tau = math.tan(thp[i])
            g_d, g_t, g_th = parallel_gradient_law(dp, on, dti, cc, tau, k, sigma)
            if full:
                h_dd, h_dt, h_dth, h_tt, h_tth, h_thth = parallel_hessian_law(
                    dp, on, dti, cc, tau, k, sigma)
            else:
                h_dd = h_dt = h_dth = h_tt = h_tth = h_thth = 0.0
        ex[6 + i] = g_d
        ex[8 + i] = g_t
        sgn = -1.0 if i == 0 else 1.0
        tdt = 1.0 if has_dt else 0.0
        # rows of ∂(dn, dt, θp)/∂pose
        r0x, r0y, r0t = -ph[i, 0], -ph[i, 1], -ph[i, 2]
        r1x, r1y, r1t = -ph[2 + i, 0] * tdt, -ph[2 + i, 1] * tdt, -ph[2 + i, 2] * tdt
        g[0] += g_d * r0x + g_t * r1x
        g[1] += g_d * r0y + g_t * r1y
        g[2] += g_d * r0t + g_t * r1t + g_th * sgn
        if not full:
            continue
        Hi = H[i]  # this tip's part of the Hessian
        rx = (r0x, r1x, 0.0)
        ry = (r0y, r1y, 0.0)
        rt = (r0t, r1t, sgn)
        Hv = ((h_dd, h_dt, h_dth), (h_dt, h_tt, h_tth), (h_dth, h_tth, h_thth))
        R = ((r0x, r0y, r0t), (r1x, r1y, r1t), (0.0, 0.0, sgn))
        for aa in range(3):
            for bb in range(3):
                hv = Hv[aa][bb]
                if hv != 0.0:
                    for u in range(3):
                        ru = R[aa][u]
                        if ru != 0.0:
                            for v in range(3):
                                Hi[u, v] += hv * ru * R[bb][v]
        # − g_d ∇²C_H(i) − g_t ∇²R(i)
        wt = g_t if has_dt else 0.0
        ex_ = -g_d * hx[i] - wt * hx[2 + i]
        ey_ = -g_d * hy[i] - wt * hy[2 + i]
        Hi[0, 2] += ex_
        Hi[2, 0] += ex_
        Hi[1, 2] += ey_
        Hi[2, 1] += ey_
        Hi[2, 2] += -g_d * htt[i] - wt * htt[2 + i]
    g[1] += mg
    if not full:
        if has_dt:
            for u in range(3):
                F[u] = g[u]
            return _maxabs(F)
        m0, m1 = z[3], z[4]
        for u in range(3):
            F[u] = g[u] + (ph[2, u] * m0 + ph[3, u] * m1)  # the tips' terms first: mirror-exact
        F[3], F[4] = C2, C3
        return _maxabs(F)
    Hs = H[0]  # the Hessian: the right tip's part plus the left tip's
    for u in range(3):
        for v in range(3):
            Hs[u, v] += H[1, u, v]
    ex[0], ex[1] = dn[0], dn[1]
    ex[2], ex[3] = dt[0], dt[1]
    ex[4], ex[5] = thp1, thp2
    for u in range(2):
        for v in range(3):
            ex[19 + 3 * u + v] = ph[2 + u, v]
    if has_dt:
        for u in range(3):
            F[u] = g[u]
            for v in range(3):
                J[u, v] = Hs[u, v]
                ex[10 + 3 * u + v] = Hs[u, v]
        return _maxabs(F)
    m0, m1 = z[3], z[4]
    Hs[0, 2] += m0 * hx[2] + m1 * hx[3]
    Hs[2, 0] += m0 * hx[2] + m1 * hx[3]
    Hs[1, 2] += m0 * hy[2] + m1 * hy[3]
    Hs[2, 1] += m0 * hy[2] + m1 * hy[3]
    Hs[2, 2] += m0 * htt[2] + m1 * htt[3]
    for u in range(3):
        F[u] = g[u] + (ph[2, u] * m0 + ph[3, u] * m1)  # the tips' terms first: mirror-exact
        for v in range(3):
            J[u, v] = Hs[u, v]
            ex[10 + 3 * u + v] = Hs[u, v]
        J[u, 3] = ph[2, u]
        J[u, 4] = ph[3, u]
        J[3, u] = ph[2, u]
        J[4, u] = ph[3, u]
    J[3, 3] = J[3, 4] = J[4, 3] = J[4, 4] = 0.0
    F[3], F[4] = C2, C3
    return _maxabs(F)


@njit(cache=True, error_model="numpy")
def _maxabs(F):
    """max|F|, NaN if any entry is NaN (as numpy's max)."""
    r = 0.0
    for u in range(F.size):
        f = abs(F[u])
        if f != f:
            return f
        if f > r:
            r = f
    return r


@njit(cache=True, error_model="numpy")
def _solve(J, F, step):
    """step = −J⁻¹F by LU with partial pivoting (J destroyed; the LU copied above).

    False when a pivot is exactly zero (numpy's LinAlgError case).
    """
    return _solve_into(J, F, step, np.empty(F.size, dtype=np.int64))


@njit(cache=True, error_model="numpy")
def _solve_into(J, F, step, piv):
    """:func:`_solve` with the pivots' array passed in, the solution written into ``step``
    (``lu_solve_into``: no array allocated)."""
    n = F.size
    lu_factor(J, piv)
    for k in range(n):
        if J[k, k] == 0.0:
            return False
    for i in range(n):
        step[i] = -F[i]
    lu_solve_into(J, piv, step)
    return True


@njit(cache=True, error_model="numpy")
def eq_classify(Q, ex):
    """Eigenvalues of the (reduced) Hessian into ex[25:28] and the kind code into ex[28]."""
    H = np.empty((3, 3))
    for u in range(3):
        for v in range(3):
            H[u, v] = ex[10 + 3 * u + v]
    hmax = 0.0
    for u in range(3):
        for v in range(3):
            hmax = max(hmax, abs(H[u, v]))
    if Q[10] != 0.0:
        S = np.empty((3, 3))  # 0.5 (H + Hᵀ), entry by entry
        for u in range(3):
            for v in range(3):
                S[u, v] = 0.5 * (H[u, v] + H[v, u])
        ev = np.linalg.eigvalsh(S)
        ne = 3
        for u in range(3):
            ex[25 + u] = ev[u]
    else:
        # tangent of the two rolling constraints: PhiR's null space (3×1)
        a0, a1, a2 = ex[19], ex[20], ex[21]
        b0, b1, b2 = ex[22], ex[23], ex[24]
        n0, n1, n2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        n0, n1, n2 = n0 / nn, n1 / nn, n2 / nn
        nv = (n0, n1, n2)
        e = 0.0
        for u in range(3):
            for v in range(3):
                e += nv[u] * H[u, v] * nv[v]
        ex[25] = e
        ex[26] = ex[27] = 0.0
        ne = 1
    scale = 1e-300
    for u in range(ne):
        scale = max(scale, abs(ex[25 + u]))
    scale = max(scale, hmax)
    tol = Q[12] * scale
    allpos = True
    allneg = True
    anyzero = False
    for u in range(ne):
        e = ex[25 + u]
        if not e > tol:
            allpos = False
        if not e < -tol:
            allneg = False
        if abs(e) <= tol:
            anyzero = True
    if allpos:
        kind = 0
    elif allneg:
        kind = 2
    elif anyzero:
        kind = 3
    else:
        kind = 1
    ex[28] = kind
    return kind


@njit(cache=True, error_model="numpy")
def eq_newton(th1, th2, z0, Q, ex):
    """Damped Newton of ``EquilibriumSolver._newton``: returns (z, ok, it, r).

    ``ex`` holds the local quantities at the returned z, classified
    (ex[28] ≥ 0) when ok.
    """
    z = z0.copy()
    ok, it, r = _newton_ws(th1, th2, z, Q, ex, _workspace(z.size, ex.size))
    return z, ok, it, r


@njit(cache=True, error_model="numpy")
def _workspace(n, nex):
    """The work arrays of :func:`_newton_ws` for ``n`` unknowns (allocated once per
    solve, or once per continuation: its steps reuse them)."""
    return (
        np.empty(n),
        np.empty((n, n)),
        np.empty(n),
        np.empty((n, n)),
        np.empty(nex),
        np.empty(n),
        np.empty(n),
        np.empty(n, dtype=np.int64),
        np.empty((4, 3)),
        np.empty(3),
        np.empty((2, 3, 3)),
    )


@njit(cache=True, error_model="numpy")
def _newton_ws(th1, th2, z, Q, ex, ws):
    """:func:`eq_newton` on the start ``z`` in place (the answer overwrites it), with the
    work arrays ``ws`` of :func:`_workspace`: returns (ok, it, r)."""
    F, J, Fn, Jn, exn, step, zn, piv, ph, g, H = ws
    n = z.size
    rtol, stol, maxit = Q[13], Q[14], int(Q[15])
    ex[28] = -1.0
    r = _eval_into(th1, th2, z, Q, F, J, ex, ph, g, H, True)
    for it in range(1, maxit + 1):
        if not _solve_into(J, F, step, piv):
            return False, it, r
        for i in range(n):
            if not math.isfinite(step[i]):
                return False, it, r
        lam = 1.0
        full = True  # the full step usually passes: its Jacobian is wanted next
        while True:
            for i in range(n):
                zn[i] = z[i] + lam * step[i]
            rn = _eval_into(th1, th2, zn, Q, Fn, Jn, exn, ph, g, H, full)
            if not rn == rn:
                rn = math.inf
            if rn < r or lam < 1e-4:
                break
            lam *= 0.5
            full = False  # a trial point: its residual decides
        if not math.isfinite(rn):
            return False, it, r
        if not full:
            _eval_into(th1, th2, zn, Q, Fn, Jn, exn, ph, g, H, True)
        z[:] = zn
        F[:] = Fn
        J[:, :] = Jn
        ex[:] = exn
        r = rn
        smax = 0.0
        for i in range(3):
            smax = max(smax, abs(step[i]))
        if r < rtol or (lam == 1.0 and smax < stol):
            eq_classify(Q, ex)
            return True, it, r
    ex[28] = -1.0
    return False, maxit, r


@njit(cache=True, error_model="numpy")
def eq_valid(Q, ex, min_dn_fraction):
    """Whether the iterate in ``ex`` is inside validity (``EquilibriumSolver._validity_error``
    is None): 0 < dn, dn above ``min_dn_fraction`` a, dn < a, cap edge angle below 90°.

    Only the verdict: where it is False the solver rebuilds the diagnosis from ``ex`` with
    the readable check (the cap edge angle is ``fingertip.cap_edge_angle``'s scalar form).
    """
    a = Q[3]
    for i in range(2):
        d = ex[i]
        if d <= 0.0 or d <= min_dn_fraction * a or d >= a:
            return False
        cap = abs(ex[4 + i]) + math.acos(min(max(1.0 - max(d, 0.0) / a, -1.0), 1.0))
        if cap >= 0.5 * math.pi:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _min_eigenvalue(Q, ex):
    if Q[10] > 0.5:
        return min(ex[25], min(ex[26], ex[27]))
    return ex[25]


@njit(cache=True, error_model="numpy")
def eq_follow(a0, d, z, lam, Q, Qc, P, ex, exr):
    """The step-controlled continuation of ``EquilibriumSolver._follow``, in one call.

    From the minimum ``z`` (its local quantities ``ex``, smallest eigenvalue ``lam``) at
    joint angles ``a0`` along ``a0 + s d``, 0 ≤ s ≤ 1; Newton with ``Qc`` (``Q`` with the
    continuation's iteration cap).  ``P``: [1/L, h_max, h_min, span, fold_tol_rad, growth,
    fold_approach, jump_ratio, max_steps, min_dn_fraction].

    Returns ``(status, s, sn, why, iterations)``; ``z`` and ``ex`` hold the last accepted
    minimum (at ``s``).  status 0: the target reached (s = 1); 1: the branch ends between
    ``s`` and the rejected ``sn`` (``why`` 1 Newton failed, 2 invalid, 3 not a minimum —
    its kind in ``exr[28]`` —, 4 a jump in pose; ``exr`` the rejected iterate); 2: more
    than ``max_steps`` steps.
    """
    n = z.size
    ws = _workspace(n, ex.size)
    inv_l, h_max, h_min, span, tol = P[0], P[1], P[2], P[3], P[4]
    growth, approach, jump, max_steps, min_dn = P[5], P[6], P[7], int(P[8]), P[9]
    zp = z.copy()
    guess = np.empty(n)
    an = np.empty(2)
    s, h, sp = 0.0, h_max, -1.0  # sp < 0: no minimum before z yet
    s_hi = -1.0  # < 0: no rejected step beyond s
    it_total = 0
    for _ in range(max_steps):
        sn = min(s + h, 1.0)
        for i in range(2):
            an[i] = a0[i] + sn * d[i]
        if sp < 0.0:
            guess[:] = z
        else:
            f = (sn - s) / (s - sp)
            for i in range(n):
                guess[i] = z[i] + (z[i] - zp[i]) * f
        zn = guess  # Newton's answer overwrites its start
        ok, it, r = _newton_ws(an[0], an[1], zn, Qc, exr, ws)
        it_total += it
        why = 0
        if not ok:
            why = 1
        elif not eq_valid(Q, exr, min_dn):
            why = 2
        elif exr[28] != 0.0:
            why = 3
        elif sp >= 0.0:
            moved = 0.0
            before = 0.0
            for i in range(3):
                sc = inv_l if i < 2 else 1.0
                moved = max(moved, abs((zn[i] - z[i]) * sc))
                before = max(before, abs((z[i] - zp[i]) * sc))
            grew = max(1.0, (sn - s) / (s - sp))
            if moved > jump * max(before * grew, 1e-9):
                why = 4
        if why == 0:
            lam_n = _min_eigenvalue(Q, exr)
            h_next = min(h_max, growth * (sn - s))
            if lam_n < lam:
                # lambda^2 ~ c (s* - s) near the fold: the distance left to it
                e = lam_n**2 * (sn - s) / (lam**2 - lam_n**2)
                h_next = min(h_next, max(approach * e, h_min))
            sp = s
            zp[:] = z
            s = sn
            z[:] = zn
            ex[:] = exr
            lam = lam_n
            if s >= 1.0:
                return 0, s, sn, 0, it_total
            h = max(h_next, h_min)
            if s_hi >= 0.0:
                if s >= s_hi:
                    s_hi = -1.0
                elif (s_hi - s) * span <= tol:
                    # a rejection from a start farther away counts only when repeated
                    h = s_hi - s
                else:
                    h = min(h, 0.5 * (s_hi - s))  # bisect the bracket
        else:
            if (sn - s) * span <= tol:
                return 1, s, sn, why, it_total
            s_hi = sn
            h = 0.5 * (s_hi - s)
    return 2, s, s, 0, it_total

"""Compiled kinematics and dynamics kernels (numba), shared by kinematics.py and dynamics.py.

One implementation of the math of rspm-model.md, written allocation-free on 3-tuples so one
state costs about a microsecond. Public code calls the wrappers in ``kinematics.py`` and
``dynamics.py``, which validate inputs and raise the toolkit's errors; nothing here raises.

Conventions (rspm-model.md):
- x = (phi, theta, psi), Q = Rx(phi) Ry(theta) Rz(psi), omega = E(x) xdot.
- w_i(Theta_i) of Eq. (2); dw_i/dTheta_i = w_i x u_i =: t_i, so the proximal link turns about -u_i.
- J_theta,ii = t_i . v_i, J_x row i = n_i = w_i x v_i, Thetadot = J_theta^-1 J_x omega.
- Passive rates: omega = -Thetadot_i u_i + betadot_i w_i + zetadot_i v_i.

Every "dot" quantity is the time derivative along the given xdot, computed analytically
(forward-mode by hand), so J-dot is exact.

Packed parameter layout (``RobotParams.packed``):
  0 alpha1, 1 alpha2, 2 gamma, 3:6 eta, 6 m_prox, 7 r_prox, 8:17 I_prox (row-major),
  17 m_dist, 18 r_dist, 19:28 I_dist, 28 m_mp, 29:32 com_mp (MP frame), 32:41 I_mp, 41:44 g.
"""

import math

import numpy as np
from numba import njit

# Status codes of the limb solve, reported per state by the batch kernels.
OK = 0
UNREACHABLE = 1  # no real root of the loop-closure equation (Eq. (4))

_jit = njit(cache=True, fastmath=False, nogil=True)


# -- 3-vectors as tuples ----------------------------------------------------------------------
@_jit
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@_jit
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@_jit
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@_jit
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@_jit
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@_jit
def axpy(s, a, b):
    """s * a + b."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@_jit
def unit(a):
    return scale(1.0 / math.sqrt(dot(a, a)), a)


@_jit
def combine3(c, cols):
    """c[0] cols[0] + c[1] cols[1] + c[2] cols[2]."""
    return axpy(c[0], cols[0], axpy(c[1], cols[1], scale(c[2], cols[2])))


@_jit
def sym_matvec(m, a):
    """m (flat row-major 3x3 array slice, symmetric) times a."""
    return (
        m[0] * a[0] + m[1] * a[1] + m[2] * a[2],
        m[3] * a[0] + m[4] * a[1] + m[5] * a[2],
        m[6] * a[0] + m[7] * a[1] + m[8] * a[2],
    )


@_jit
def frame_matvec(frame, inertia_body, a):
    """R I_B R^T a, with R's columns the body axes ``frame`` expressed in the world."""
    a_body = (dot(frame[0], a), dot(frame[1], a), dot(frame[2], a))
    return combine3(sym_matvec(inertia_body, a_body), frame)


# -- geometry ---------------------------------------------------------------------------------
@_jit
def actuated_axis(p, i):
    """u_i of Eq. (1) and the in-plane basis (a_i, b_i): w_i = c1 u_i + s1 (cT a_i + sT b_i)."""
    se, ce = math.sin(p[3 + i]), math.cos(p[3 + i])
    sg, cg = math.sin(p[2]), math.cos(p[2])
    u = (-se * sg, -ce * sg, cg)
    a = (-ce, se, 0.0)
    b = (cg * se, ce * cg, sg)
    return u, a, b


@_jit
def euler_terms(x, xd):
    """Columns of Q and E, their rates, omega, and omega-dot's velocity-product part."""
    s1, c1 = math.sin(x[0]), math.cos(x[0])
    s2, c2 = math.sin(x[1]), math.cos(x[1])
    s3, c3 = math.sin(x[2]), math.cos(x[2])
    # Q = Rx Ry Rz, stored by columns.
    q0 = (c2 * c3, c1 * s3 + s1 * s2 * c3, s1 * s3 - c1 * s2 * c3)
    q1 = (-c2 * s3, c1 * c3 - s1 * s2 * s3, s1 * c3 + c1 * s2 * s3)
    q2 = (s2, -s1 * c2, c1 * c2)
    e0 = (1.0, 0.0, 0.0)
    e1 = (0.0, c1, s1)
    e2 = q2
    w1 = scale(xd[0], e0)
    w12 = axpy(xd[1], e1, w1)
    omega = axpy(xd[2], e2, w12)
    ed0 = (0.0, 0.0, 0.0)
    ed1 = cross(w1, e1)
    ed2 = cross(w12, e2)
    return (q0, q1, q2), (e0, e1, e2), (ed0, ed1, ed2), omega


@_jit
def platform_axis(p, i, q_cols):
    """v_i = Q v_i0 with v_i0 = u_(i-1) (cyclic), and v_i0 itself."""
    v0, _, _ = actuated_axis(p, (i + 2) % 3)
    return combine3(v0, q_cols), v0


@_jit
def solve_theta(p, u, a, b, v):
    """Actuated angle of one limb in the working mode (rspm-model.md §2), and its status.

    w.v = A cos T + B sin T + C = cos alpha2; with R cos(T - phi0) = A cos T + B sin T the two
    roots are phi0 +- acos(-D/R); the working mode (J_theta,ii = -R sin(T - phi0) > 0) is the
    minus root.
    """
    s1 = math.sin(p[0])
    big_a = s1 * dot(a, v)
    big_b = s1 * dot(b, v)
    big_d = math.cos(p[0]) * dot(u, v) - math.cos(p[1])
    r = math.sqrt(big_a * big_a + big_b * big_b)
    ratio = -big_d / r if r > 0.0 else math.inf
    if not abs(ratio) <= 1.0:
        return math.nan, ratio, UNREACHABLE
    theta = math.atan2(big_b, big_a) - math.acos(ratio)
    if theta <= -math.pi:
        theta += 2.0 * math.pi
    elif theta > math.pi:
        theta -= 2.0 * math.pi
    return theta, ratio, OK


@_jit
def limb(p, i, q_cols, e_cols, ed_cols, omega, xd):
    """Everything about limb i at (x, xdot): vectors, angles, Jacobian rows and their rates.

    Returns a tuple; see the unpacking in ``kinematics_into`` for its fields.
    """
    u, a, b = actuated_axis(p, i)
    v, v0 = platform_axis(p, i, q_cols)
    theta, ratio, status = solve_theta(p, u, a, b, v)
    st, ct = math.sin(theta), math.cos(theta)
    s1, c1 = math.sin(p[0]), math.cos(p[0])
    in_plane = axpy(ct, a, scale(st, b))  # proximal body x axis
    w = axpy(c1, u, scale(s1, in_plane))
    t = cross(w, u)  # dw/dTheta
    n = cross(w, v)  # row of J_x
    j_theta = dot(t, v)
    n2 = dot(n, n)
    g = scale(1.0 / n2, cross(v, n))  # betadot = g . (omega + Thetadot u)
    k = scale(-1.0 / n2, cross(w, n))  # zetadot = k . (omega + Thetadot u)

    sigma = (dot(n, e_cols[0]) / j_theta, dot(n, e_cols[1]) / j_theta, dot(n, e_cols[2]) / j_theta)
    theta_dot = dot(sigma, xd)
    w_dot = scale(theta_dot, t)
    v_dot = cross(omega, v)
    n_dot = add(cross(w_dot, v), cross(w, v_dot))
    j_theta_dot = dot(cross(w_dot, u), v) + dot(t, v_dot)
    sigma_dot = (
        (dot(n_dot, e_cols[0]) + dot(n, ed_cols[0]) - sigma[0] * j_theta_dot) / j_theta,
        (dot(n_dot, e_cols[1]) + dot(n, ed_cols[1]) - sigma[1] * j_theta_dot) / j_theta,
        (dot(n_dot, e_cols[2]) + dot(n, ed_cols[2]) - sigma[2] * j_theta_dot) / j_theta,
    )
    n2_dot_ratio = 2.0 * dot(n, n_dot) / n2
    g_dot = axpy(-n2_dot_ratio, g, scale(1.0 / n2, add(cross(v_dot, n), cross(v, n_dot))))
    k_dot = axpy(-n2_dot_ratio, k, scale(-1.0 / n2, add(cross(w_dot, n), cross(w, n_dot))))

    # Columns of d(omega + Thetadot u)/dxdot and their rates.
    r_cols = (
        axpy(sigma[0], u, e_cols[0]),
        axpy(sigma[1], u, e_cols[1]),
        axpy(sigma[2], u, e_cols[2]),
    )
    rd_cols = (
        axpy(sigma_dot[0], u, ed_cols[0]),
        axpy(sigma_dot[1], u, ed_cols[1]),
        axpy(sigma_dot[2], u, ed_cols[2]),
    )
    rho = (dot(g, r_cols[0]), dot(g, r_cols[1]), dot(g, r_cols[2]))
    rho_dot = (
        dot(g_dot, r_cols[0]) + dot(g, rd_cols[0]),
        dot(g_dot, r_cols[1]) + dot(g, rd_cols[1]),
        dot(g_dot, r_cols[2]) + dot(g, rd_cols[2]),
    )
    zeta = (dot(k, r_cols[0]), dot(k, r_cols[1]), dot(k, r_cols[2]))
    zeta_dot = (
        dot(k_dot, r_cols[0]) + dot(k, rd_cols[0]),
        dot(k_dot, r_cols[1]) + dot(k, rd_cols[1]),
        dot(k_dot, r_cols[2]) + dot(k, rd_cols[2]),
    )
    return (
        status, ratio, theta, u, w, v, v0, in_plane, t, n, j_theta,
        sigma, sigma_dot, rho, rho_dot, zeta, zeta_dot, w_dot,
    )  # fmt: skip


@_jit
def body_terms(frame, inertia_body, mass, com, omega_b, jw, jw_dot, gravity, mx, cx, gx):
    """Add one body's share of J^T M J, J^T (W M J + M J-dot) and -J^T w_G (Eqs. (29)-(35)).

    ``jw``/``jw_dot``: columns of the body's angular-velocity Jacobian and its rate; the linear
    rows of the twist Jacobian are J_v = -CPM(c) J_w (the com moves on a sphere about O).
    """
    com_dot = cross(omega_b, com)
    jv = (cross(jw[0], com), cross(jw[1], com), cross(jw[2], com))
    jv_dot = (
        add(cross(jw_dot[0], com), cross(jw[0], com_dot)),
        add(cross(jw_dot[1], com), cross(jw[1], com_dot)),
        add(cross(jw_dot[2], com), cross(jw[2], com_dot)),
    )
    i_jw = (
        frame_matvec(frame, inertia_body, jw[0]),
        frame_matvec(frame, inertia_body, jw[1]),
        frame_matvec(frame, inertia_body, jw[2]),
    )
    i_jw_dot = (
        frame_matvec(frame, inertia_body, jw_dot[0]),
        frame_matvec(frame, inertia_body, jw_dot[1]),
        frame_matvec(frame, inertia_body, jw_dot[2]),
    )
    for col in range(3):
        coriolis_col = add(cross(omega_b, i_jw[col]), i_jw_dot[col])  # W M J + M J-dot
        for row in range(3):
            mx[row, col] += dot(jw[row], i_jw[col]) + mass * dot(jv[row], jv[col])
            cx[row, col] += dot(jw[row], coriolis_col) + mass * dot(jv[row], jv_dot[col])
    for row in range(3):
        gx[row] -= mass * dot(jv[row], gravity)


@_jit
def limb_bodies(p, lk, omega_p, omega_d):
    """Frames, coms and Jacobian columns of the proximal and distal links of one limb."""
    (_, _, _, u, w, v, _, in_plane, _, _, _, sigma, sigma_dot, rho, rho_dot, _, _, w_dot) = lk
    c2 = math.cos(p[1])
    frame_p = (in_plane, cross(u, in_plane), u)
    dx = unit(axpy(-c2, w, v))
    frame_d = (dx, cross(w, dx), w)
    com_p = scale(p[7], unit(add(u, w)))
    com_d = scale(p[18], unit(add(w, v)))
    jw_p = (scale(-sigma[0], u), scale(-sigma[1], u), scale(-sigma[2], u))
    jwd_p = (scale(-sigma_dot[0], u), scale(-sigma_dot[1], u), scale(-sigma_dot[2], u))
    jw_d = (axpy(rho[0], w, jw_p[0]), axpy(rho[1], w, jw_p[1]), axpy(rho[2], w, jw_p[2]))
    jwd_d = (
        axpy(rho_dot[0], w, axpy(rho[0], w_dot, jwd_p[0])),
        axpy(rho_dot[1], w, axpy(rho[1], w_dot, jwd_p[1])),
        axpy(rho_dot[2], w, axpy(rho[2], w_dot, jwd_p[2])),
    )
    return frame_p, com_p, jw_p, jwd_p, frame_d, com_d, jw_d, jwd_d


@_jit
def inverse3(m):
    """Inverse of a 3x3 array and its determinant (adjugate formula)."""
    out = np.empty((3, 3))
    out[0, 0] = m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]
    out[0, 1] = m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2]
    out[0, 2] = m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]
    out[1, 0] = m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]
    out[1, 1] = m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]
    out[1, 2] = m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2]
    out[2, 0] = m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]
    out[2, 1] = m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]
    out[2, 2] = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    det = m[0, 0] * out[0, 0] + m[0, 1] * out[1, 0] + m[0, 2] * out[2, 0]
    for r in range(3):
        for c in range(3):
            out[r, c] /= det
    return out, det


@_jit
def dynamics_into(p, x, xd, h_out, c_out, g_out, js_out, work):
    """H, C, G (Eq. (35)) and J_sigma at one state; returns (status, limb) of the first failure.

    ``work`` is a (3, 3, 3) scratch array: J^T M J, J^T(WMJ + MJdot), and J_sigma.
    """
    q_cols, e_cols, ed_cols, omega = euler_terms(x, xd)
    gravity = (p[41], p[42], p[43])
    mx, cx, jsig = work[0], work[1], work[2]
    mx[:] = 0.0
    cx[:] = 0.0
    gx = g_out
    gx[:] = 0.0
    for i in range(3):
        lk = limb(p, i, q_cols, e_cols, ed_cols, omega, xd)
        if lk[0] != OK:
            return lk[0], i
        u, w = lk[3], lk[4]
        sigma, rho = lk[11], lk[13]
        theta_dot = dot(sigma, xd)
        omega_p = scale(-theta_dot, u)
        omega_d = axpy(dot(rho, xd), w, omega_p)
        frame_p, com_p, jw_p, jwd_p, frame_d, com_d, jw_d, jwd_d = limb_bodies(
            p, lk, omega_p, omega_d
        )
        body_terms(frame_p, p[8:17], p[6], com_p, omega_p, jw_p, jwd_p, gravity, mx, cx, gx)
        body_terms(frame_d, p[19:28], p[17], com_d, omega_d, jw_d, jwd_d, gravity, mx, cx, gx)
        for k in range(3):
            jsig[i, k] = sigma[k]
    com_mp = combine3((p[29], p[30], p[31]), q_cols)
    body_terms(q_cols, p[32:41], p[28], com_mp, omega, e_cols, ed_cols, gravity, mx, cx, gx)
    # tau = J_sigma^-T (...) since J^T AT = J_sigma^T.
    inv, _ = inverse3(jsig)
    for r in range(3):
        for c in range(3):
            js_out[r, c] = jsig[r, c]
            h_out[r, c] = inv[0, r] * mx[0, c] + inv[1, r] * mx[1, c] + inv[2, r] * mx[2, c]
            c_out[r, c] = inv[0, r] * cx[0, c] + inv[1, r] * cx[1, c] + inv[2, r] * cx[2, c]
    g0, g1, g2 = gx[0], gx[1], gx[2]
    for r in range(3):
        g_out[r] = inv[0, r] * g0 + inv[1, r] * g1 + inv[2, r] * g2
    return OK, -1


@_jit
def dynamics_batch(p, xs, xds, h_out, c_out, g_out, js_out, status_out):
    work = np.empty((3, 3, 3))
    first_bad = -1
    for s in range(xs.shape[0]):
        status, limb_index = dynamics_into(
            p, xs[s], xds[s], h_out[s], c_out[s], g_out[s], js_out[s], work
        )
        status_out[s] = status * 10 + limb_index + 1 if status != OK else 0
        if status != OK and first_bad < 0:
            first_bad = s
    return first_bad


@_jit
def kinematics_into(p, x, xd, ints, vecs, mats, bodies):
    """Full kinematic state at (x, xdot) for the public API (not the hot path).

    ints (2,): status, failing limb.
    vecs (12, 3): theta, ratio, J_theta diag, beta, zeta, theta_dot, beta_dot, zeta_dot,
                  theta_ddot_bias, beta_ddot_bias, zeta_ddot_bias, omega.
    mats (13, 3, 3): u, w, v, J_x, E, J_sigma, J_p, J_zeta, sigma_dot, rho_dot, zeta_dot rows,
                     Q, E_dot.
    bodies (7, 4, 3, 3): per body (p1, d1, p2, d2, p3, d3, MP): J_w, J_v, J_w_dot, J_v_dot,
                         stored by columns ([body, kind, column, component]).
    """
    q_cols, e_cols, ed_cols, omega = euler_terms(x, xd)
    ints[0], ints[1] = OK, -1
    for k in range(3):
        vecs[11, k] = omega[k]
        for r in range(3):
            mats[4, r, k] = e_cols[k][r]
            mats[11, r, k] = q_cols[k][r]
            mats[12, r, k] = ed_cols[k][r]
    for i in range(3):
        lk = limb(p, i, q_cols, e_cols, ed_cols, omega, xd)
        (status, ratio, theta, u, w, v, v0, _, t, n, j_theta,
         sigma, sigma_dot, rho, rho_dot, zeta, zeta_dot, _) = lk  # fmt: skip
        vecs[0, i], vecs[1, i] = theta, ratio
        if status != OK:
            ints[0], ints[1] = status, i
            return
        vecs[2, i] = j_theta
        # Passive angles: beta about w from unit(w x u) (proximal) to unit(v x w) (distal);
        # zeta about v from unit(v x w) (distal) to unit(Q (v0 x e_z)) (MP).
        y1 = unit(t)
        y2 = unit(scale(-1.0, n))
        vecs[3, i] = math.atan2(dot(w, cross(y1, y2)), dot(y1, y2))
        m_mp = unit(combine3(cross(v0, (0.0, 0.0, 1.0)), q_cols))
        vecs[4, i] = math.atan2(dot(v, cross(y2, m_mp)), dot(y2, m_mp))
        vecs[5, i] = dot(sigma, xd)
        vecs[6, i] = dot(rho, xd)
        vecs[7, i] = dot(zeta, xd)
        vecs[8, i] = dot(sigma_dot, xd)
        vecs[9, i] = dot(rho_dot, xd)
        vecs[10, i] = dot(zeta_dot, xd)
        for k in range(3):
            mats[0, i, k], mats[1, i, k], mats[2, i, k] = u[k], w[k], v[k]
            mats[3, i, k] = n[k]
            mats[5, i, k], mats[6, i, k], mats[7, i, k] = sigma[k], rho[k], zeta[k]
            mats[8, i, k], mats[9, i, k], mats[10, i, k] = sigma_dot[k], rho_dot[k], zeta_dot[k]
        omega_p = scale(-vecs[5, i], u)
        omega_d = axpy(vecs[6, i], w, omega_p)
        _, com_p, jw_p, jwd_p, _, com_d, jw_d, jwd_d = limb_bodies(p, lk, omega_p, omega_d)
        _store_body(bodies[2 * i], jw_p, jwd_p, com_p, omega_p)
        _store_body(bodies[2 * i + 1], jw_d, jwd_d, com_d, omega_d)
    com_mp = combine3((p[29], p[30], p[31]), q_cols)
    _store_body(bodies[6], e_cols, ed_cols, com_mp, omega)


@_jit
def _store_body(out, jw, jw_dot, com, omega_b):
    com_dot = cross(omega_b, com)
    for k in range(3):
        jv = cross(jw[k], com)
        jv_dot = add(cross(jw_dot[k], com), cross(jw[k], com_dot))
        for r in range(3):
            out[0, k, r] = jw[k][r]
            out[1, k, r] = jv[r]
            out[2, k, r] = jw_dot[k][r]
            out[3, k, r] = jv_dot[r]


@_jit
def theta_batch(p, xs, theta_out, jtheta_out, status_out):
    """Actuated angles (and J_theta,ii) of many orientations; status per state (0 = ok)."""
    zero = (0.0, 0.0, 0.0)
    for s in range(xs.shape[0]):
        q_cols, _, _, _ = euler_terms(xs[s], zero)
        status_out[s] = 0
        for i in range(3):
            u, a, b = actuated_axis(p, i)
            v, _ = platform_axis(p, i, q_cols)
            theta, _, status = solve_theta(p, u, a, b, v)
            theta_out[s, i] = theta
            if status != OK:
                status_out[s] = 10 * status + i + 1
                jtheta_out[s, i] = math.nan
                continue
            st, ct = math.sin(theta), math.cos(theta)
            w = axpy(math.cos(p[0]), u, scale(math.sin(p[0]), axpy(ct, a, scale(st, b))))
            jtheta_out[s, i] = dot(cross(w, u), v)

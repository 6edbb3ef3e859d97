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
  17 m_dist, 18 r_dist, 19:28 I_dist, 28 m_mp, 29:32 com_mp (MP frame), 32:41 I_mp, 41:44 g,
  44:88 the derived constants of ``geometry_block``.
"""

import math
from enum import IntEnum

import numpy as np
from numba import njit


class Status(IntEnum):
    """Outcome of a limb solve, as the kernels report it (with the failing limb beside it)."""

    OK = 0
    UNREACHABLE = 1  # no real root of the loop-closure equation (Eq. (4))


# The same values as plain ints: the compiled code compares against these.
OK = int(Status.OK)
UNREACHABLE = int(Status.UNREACHABLE)

# The packed base entries each factor of ``params.MODEL_SCALES`` multiplies (the layout
# above): an angle's one entry, a body's mass and rotational inertia. The centre-of-mass
# distances enter the geometry block and are not listed.
FACTOR_ENTRIES = {
    "proximal_inertia": (6, *range(8, 17)),
    "distal_inertia": (17, *range(19, 28)),
    "platform_inertia": (28, *range(32, 41)),
    "alpha1": (0,),
    "alpha2": (1,),
    "gamma": (2,),
    "eta_2": (4,),
    "eta_3": (5,),
}

_jit = njit(cache=True, fastmath={"contract", "nsz", "arcp"}, error_model="numpy", nogil=True)


# -- 3-vectors as tuples ----------------------------------------------------------------------
@_jit
def dot(a, b):
    """a · b of two 3-tuples."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@_jit
def cross(a, b):
    """a × b of two 3-tuples."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@_jit
def add(a, b):
    """a + b of two 3-tuples."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@_jit
def sub(a, b):
    """a - b of two 3-tuples."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@_jit
def scale(s, a):
    """s a for a scalar s and a 3-tuple a."""
    return (s * a[0], s * a[1], s * a[2])


@_jit
def axpy(s, a, b):
    """s * a + b.

    Parameters
    ----------
    s : float
    a, b : 3-tuples
    """
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@_jit
def unit(a):
    """a / ‖a‖."""
    return scale(1.0 / math.sqrt(dot(a, a)), a)


@_jit
def combine3(c, cols):
    """c[0] cols[0] + c[1] cols[1] + c[2] cols[2]."""
    return axpy(c[0], cols[0], axpy(c[1], cols[1], scale(c[2], cols[2])))


@_jit
def geometry_block(p_base):
    """Derived constants appended to the packed parameters (trigonometry done once).

    Layout: 44 cos alpha1, 45 sin alpha1, 46 cos alpha2, 47 sin alpha2, then for each limb i
    at 48 + 12 i: u_i (Eq. (1)), a_i, b_i (w_i = c1 u_i + s1 (cos T a_i + sin T b_i), Eq. (2)),
    and v_i0 = u_(i-1) (cyclic); 84: the proximal link's inertia about its axis u_i,
    I_zz + m r_p^2 sin^2(alpha1 / 2) (its com lies at r_p unit(u_i + w_i)); 85-87: the
    constant scale factors r_p / ``|u + w|``, r_d / ``|w + v|`` and 1 / sin alpha2 (the link arcs
    are rigid): com_p = out[85] (u + w), com_d = out[86] (w + v), the distal x axis
    (v - cos alpha2 w) out[87].
    """
    out = np.empty(44)
    out[0], out[1] = math.cos(p_base[0]), math.sin(p_base[0])
    out[2], out[3] = math.cos(p_base[1]), math.sin(p_base[1])
    sg, cg = math.sin(p_base[2]), math.cos(p_base[2])
    for i in range(3):
        se, ce = math.sin(p_base[3 + i]), math.cos(p_base[3 + i])
        k = 4 + 12 * i
        # Element by element: a tuple assigned to a slice compiles numba's shape-mismatch
        # message (string formatting), seconds of compile time on a fresh install.
        out[k], out[k + 1], out[k + 2] = -se * sg, -ce * sg, cg
        out[k + 3], out[k + 4], out[k + 5] = -ce, se, 0.0
        out[k + 6], out[k + 7], out[k + 8] = cg * se, ce * cg, sg
    for i in range(3):
        j = (i + 2) % 3
        for r in range(3):
            out[4 + 12 * i + 9 + r] = out[4 + 12 * j + r]
    out[40] = p_base[16] + p_base[6] * (p_base[7] * math.sin(0.5 * p_base[0])) ** 2
    out[41] = p_base[7] / math.sqrt(2.0 + 2.0 * out[0])  # com_p = out[41] (u + w)
    out[42] = p_base[18] / math.sqrt(2.0 + 2.0 * out[2])  # com_d = out[42] (w + v)
    out[43] = 1.0 / out[3]  # distal x axis = (v - cos alpha2 w) / sin alpha2
    return out


@_jit
def actuated_axis(p, i):
    """u_i of Eq. (1) and the in-plane basis (a_i, b_i): w_i = c1 u_i + s1 (cT a_i + sT b_i)."""
    k = 48 + 12 * i
    return (
        (p[k], p[k + 1], p[k + 2]),
        (p[k + 3], p[k + 4], p[k + 5]),
        (p[k + 6], p[k + 7], p[k + 8]),
    )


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
    """v_i = Q v_i0 with v_i0 = u_(i-1) (cyclic), and v_i0 itself.

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    i : int
        The limb, 0-based.
    q_cols : three 3-tuples
        The columns of Q(x) (``euler_terms``).

    Returns
    -------
    v, v0 : 3-tuples
        v_i in the world and v_i0 in the MP frame (the world at home).
    """
    k = 48 + 12 * i + 9
    v0 = (p[k], p[k + 1], p[k + 2])
    return combine3(v0, q_cols), v0


@_jit
def solve_theta(p, u, a, b, v):
    """cos and sin of the actuated angle in the working mode (rspm-model.md §2), and status.

    w.v = A cos T + B sin T + C = cos alpha2; with R cos(T - phi0) = A cos T + B sin T the two
    roots are T = phi0 +- delta, cos delta = -D/R; the working mode (J_theta,ii =
    -R sin(T - phi0) > 0) is the minus root. cos T and sin T follow algebraically, and
    T = atan2(sin T, cos T) lies in (-pi, pi].

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    u : 3-tuple
        u_i of Eq. (1).
    a, b : 3-tuples
        The in-plane basis (a_i, b_i) of Eq. (2) (``actuated_axis``).
    v : 3-tuple
        v_i at the orientation (``platform_axis``), world frame.

    Returns
    -------
    cos_theta, sin_theta : float
        NaN when unreachable.
    ratio : float
        cos delta = -D / R; ``|ratio|`` > 1 (or R = 0) means no real root.
    status : int
        OK or UNREACHABLE.
    """
    s1 = p[45]
    big_a = s1 * dot(a, v)
    big_b = s1 * dot(b, v)
    big_d = p[44] * dot(u, v) - p[46]
    r = math.sqrt(big_a * big_a + big_b * big_b)
    ratio = -big_d / r if r > 0.0 else math.inf
    if not abs(ratio) <= 1.0:
        return math.nan, math.nan, ratio, UNREACHABLE
    cos_phi0, sin_phi0 = big_a / r, big_b / r
    sin_delta = math.sqrt(1.0 - ratio * ratio)
    cos_theta = cos_phi0 * ratio + sin_phi0 * sin_delta
    sin_theta = sin_phi0 * ratio - cos_phi0 * sin_delta
    return cos_theta, sin_theta, ratio, OK


@_jit
def limb(p, i, q_cols, e_cols, ed_cols, omega, xd):
    """Everything about limb i at (x, xdot): vectors, angles, Jacobian rows and their rates.

    Returns a tuple; see the unpacking in ``kinematics_into`` for its fields.

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    i : int
        The limb, 0-based.
    q_cols, e_cols, ed_cols : three 3-tuples each
        The columns of Q(x), E(x) and dE/dt along xdot (``euler_terms``).
    omega : 3-tuple
        The MP's angular velocity E xdot, world frame, rad/s.
    xd : (3,) array
        xdot, rad/s.
    """
    u, a, b = actuated_axis(p, i)
    v, v0 = platform_axis(p, i, q_cols)
    ct, st, ratio, status = solve_theta(p, u, a, b, v)
    c1, s1 = p[44], p[45]
    in_plane = axpy(ct, a, scale(st, b))  # proximal body x axis
    w = axpy(c1, u, scale(s1, in_plane))
    t = cross(w, u)  # dw/dTheta
    n = cross(w, v)  # row of J_x
    j_theta = dot(t, v)
    n2 = dot(n, n)
    g = scale(1.0 / n2, cross(v, n))  # betadot = g . (omega + Thetadot u)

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
    return (
        status, ratio, (ct, st), u, w, v, v0, in_plane, t, n, j_theta,
        sigma, sigma_dot, rho, rho_dot, r_cols, rd_cols, w_dot, v_dot, n_dot,
    )  # fmt: skip


@_jit
def zeta_rows(lk):
    """Row of zetadot = J_zeta xdot (MP about v_i relative to distal i) and its rate.

    zetadot = k . (omega + Thetadot u) with k = -(w x n) / ``|n|^2``.
    """
    w, n = lk[4], lk[9]
    r_cols, rd_cols, w_dot, n_dot = lk[15], lk[16], lk[17], lk[19]
    n2 = dot(n, n)
    k = scale(-1.0 / n2, cross(w, n))
    k_dot = axpy(
        -2.0 * dot(n, n_dot) / n2, k, scale(-1.0 / n2, add(cross(w_dot, n), cross(w, n_dot)))
    )
    zeta = (dot(k, r_cols[0]), dot(k, r_cols[1]), dot(k, r_cols[2]))
    zeta_dot = (
        dot(k_dot, r_cols[0]) + dot(k, rd_cols[0]),
        dot(k_dot, r_cols[1]) + dot(k, rd_cols[1]),
        dot(k_dot, r_cols[2]) + dot(k, rd_cols[2]),
    )
    return zeta, zeta_dot


@_jit
def rotated_inertia(frame, inertia_body):
    """Rows of R I_B R^T, with R's columns the body axes ``frame`` expressed in the world."""
    ib = inertia_body
    # T = R I_B (rows r: sum_j R[r, j] I_B[j, :]); I_W = T R^T.
    rows_r = (
        (frame[0][0], frame[1][0], frame[2][0]),
        (frame[0][1], frame[1][1], frame[2][1]),
        (frame[0][2], frame[1][2], frame[2][2]),
    )
    ib_cols = ((ib[0], ib[3], ib[6]), (ib[1], ib[4], ib[7]), (ib[2], ib[5], ib[8]))
    t = (
        (dot(rows_r[0], ib_cols[0]), dot(rows_r[0], ib_cols[1]), dot(rows_r[0], ib_cols[2])),
        (dot(rows_r[1], ib_cols[0]), dot(rows_r[1], ib_cols[1]), dot(rows_r[1], ib_cols[2])),
        (dot(rows_r[2], ib_cols[0]), dot(rows_r[2], ib_cols[1]), dot(rows_r[2], ib_cols[2])),
    )
    return (
        (dot(t[0], rows_r[0]), dot(t[0], rows_r[1]), dot(t[0], rows_r[2])),
        (dot(t[1], rows_r[0]), dot(t[1], rows_r[1]), dot(t[1], rows_r[2])),
        (dot(t[2], rows_r[0]), dot(t[2], rows_r[1]), dot(t[2], rows_r[2])),
    )


@_jit
def matvec(rows, a):
    """M a for M given by its three rows."""
    return (dot(rows[0], a), dot(rows[1], a), dot(rows[2], a))


@_jit
def body_terms(frame, inertia_body, mass, com, omega_b, jw, jw_dot, gravity):
    """One body's share of J^T M J, J^T (W M J + M J-dot) and -J^T w_G (Eqs. (29)-(35)).

    ``jw``/``jw_dot``: columns of the body's angular-velocity Jacobian and its rate; the linear
    rows of the twist Jacobian are J_v = -CPM(c) J_w (the com moves on a sphere about O).
    Returns the upper triangle of J^T M J (6-tuple: 00 01 02 11 12 22), the 3 x 3 Coriolis
    share by rows (3-tuple of rows) and the gravity share.

    Parameters
    ----------
    frame : three 3-tuples
        The body's axes x, y, z in the world (the columns of its rotation).
    inertia_body : (9,) array
        Its rotational inertia about the centre of mass in the body frame, row-major, kg·m².
    mass : float
        kg.
    com : 3-tuple
        Its centre of mass in the world, from O, m.
    omega_b : 3-tuple
        Its angular velocity, world frame, rad/s.
    jw, jw_dot : three 3-tuples each
        The columns of d omega_b / d xdot and their time derivative.
    gravity : 3-tuple
        m/s², world frame.
    """
    inertia_world = rotated_inertia(frame, inertia_body)
    com_dot = cross(omega_b, com)
    jv = (cross(jw[0], com), cross(jw[1], com), cross(jw[2], com))
    i_jw = (
        matvec(inertia_world, jw[0]),
        matvec(inertia_world, jw[1]),
        matvec(inertia_world, jw[2]),
    )
    mass_jv = (scale(mass, jv[0]), scale(mass, jv[1]), scale(mass, jv[2]))
    m_upper = (
        dot(jw[0], i_jw[0]) + dot(mass_jv[0], jv[0]),
        dot(jw[0], i_jw[1]) + dot(mass_jv[0], jv[1]),
        dot(jw[0], i_jw[2]) + dot(mass_jv[0], jv[2]),
        dot(jw[1], i_jw[1]) + dot(mass_jv[1], jv[1]),
        dot(jw[1], i_jw[2]) + dot(mass_jv[1], jv[2]),
        dot(jw[2], i_jw[2]) + dot(mass_jv[2], jv[2]),
    )
    # Columns of (W M J + M J-dot): angular rows omega x I J_w + I J_w-dot, linear m J_v-dot.
    ang = (
        add(cross(omega_b, i_jw[0]), matvec(inertia_world, jw_dot[0])),
        add(cross(omega_b, i_jw[1]), matvec(inertia_world, jw_dot[1])),
        add(cross(omega_b, i_jw[2]), matvec(inertia_world, jw_dot[2])),
    )
    lin = (
        add(cross(jw_dot[0], com), cross(jw[0], com_dot)),
        add(cross(jw_dot[1], com), cross(jw[1], com_dot)),
        add(cross(jw_dot[2], com), cross(jw[2], com_dot)),
    )
    c_rows = (
        (
            dot(jw[0], ang[0]) + dot(mass_jv[0], lin[0]),
            dot(jw[0], ang[1]) + dot(mass_jv[0], lin[1]),
            dot(jw[0], ang[2]) + dot(mass_jv[0], lin[2]),
        ),
        (
            dot(jw[1], ang[0]) + dot(mass_jv[1], lin[0]),
            dot(jw[1], ang[1]) + dot(mass_jv[1], lin[1]),
            dot(jw[1], ang[2]) + dot(mass_jv[1], lin[2]),
        ),
        (
            dot(jw[2], ang[0]) + dot(mass_jv[2], lin[0]),
            dot(jw[2], ang[1]) + dot(mass_jv[2], lin[1]),
            dot(jw[2], ang[2]) + dot(mass_jv[2], lin[2]),
        ),
    )
    g_share = (-dot(mass_jv[0], gravity), -dot(mass_jv[1], gravity), -dot(mass_jv[2], gravity))
    return m_upper, c_rows, g_share


@_jit
def rotor_terms(axial_inertia, mass, axis, com, sigma, sigma_dot, gravity):
    """``body_terms`` for a proximal link, a rotor about the fixed axis u_i.

    With J_w = -u sigma, every term collapses exactly: J^T M J = I_axis sigma^T sigma,
    J^T (W M J + M J-dot) = I_axis sigma^T sigma-dot, -J^T w_G = m sigma^T (u x c) . g.

    Parameters
    ----------
    axial_inertia : float
        I_axis, the link's inertia about u_i through O, kg·m² (``geometry_block``).
    mass : float
        kg.
    axis : 3-tuple
        u_i.
    com : 3-tuple
        The link's centre of mass in the world, from O, m.
    sigma, sigma_dot : 3-tuples
        Row i of J_sigma and its time derivative.
    gravity : 3-tuple
        m/s², world frame.
    """
    lever = mass * dot(cross(axis, com), gravity)
    s = scale(axial_inertia, sigma)
    m_upper = (
        s[0] * sigma[0], s[0] * sigma[1], s[0] * sigma[2],
        s[1] * sigma[1], s[1] * sigma[2], s[2] * sigma[2],
    )  # fmt: skip
    c_rows = (scale(s[0], sigma_dot), scale(s[1], sigma_dot), scale(s[2], sigma_dot))
    return m_upper, c_rows, scale(lever, sigma)


@_jit
def add6(a, b):
    """a + b of two 6-tuples."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@_jit
def add_terms(acc, terms):
    """Sum of two (J^T M J upper, Coriolis rows, gravity) triples."""
    m, c, g = acc
    dm, dc, dg = terms
    return add6(m, dm), (add(c[0], dc[0]), add(c[1], dc[1]), add(c[2], dc[2])), add(g, dg)


@_jit
def limb_bodies(p, lk, omega_p, omega_d):
    """Frames, coms and Jacobian columns of the proximal and distal links of one limb.

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    lk : tuple
        The limb's ``limb`` tuple.
    omega_p, omega_d : 3-tuples
        The links' angular velocities, rad/s (not used).

    Returns
    -------
    tuple
        frame_p, com_p, jw_p, jwd_p, frame_d, com_d, jw_d, jwd_d: for each link its axes
        and centre of mass in the world and the columns of its angular-velocity Jacobian
        and their rates.
    """
    (_, _, _, u, w, v, _, in_plane, _, _, _, sigma, sigma_dot, rho, rho_dot) = lk[:15]
    w_dot = lk[17]
    c2 = p[46]
    frame_p = (in_plane, cross(u, in_plane), u)
    dx = scale(p[87], axpy(-c2, w, v))
    frame_d = (dx, cross(w, dx), w)
    com_p = scale(p[85], add(u, w))
    com_d = scale(p[86], add(w, v))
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
def inverse_columns(m):
    """Columns of the inverse of the 3x3 array ``m`` (adjugate formula)."""
    r0 = (m[0, 0], m[0, 1], m[0, 2])
    r1 = (m[1, 0], m[1, 1], m[1, 2])
    r2 = (m[2, 0], m[2, 1], m[2, 2])
    # m @ [r1 x r2, r2 x r0, r0 x r1] = det I.
    c0, c1, c2 = cross(r1, r2), cross(r2, r0), cross(r0, r1)
    inv_det = 1.0 / dot(r0, c0)
    return scale(inv_det, c0), scale(inv_det, c1), scale(inv_det, c2)


@_jit
def dynamics_into(p, x, xd, h_out, c_out, g_out, js_out, jsd_out):
    """H, C, G (Eq. (35)), J_sigma and its rate at one state.

    Returns (status, limb) of the first failure (limb -1 when OK).

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xd : (3,) array
        Euler-angle rates, rad/s.
    h_out, c_out : (3, 3) arrays
        Receive H (kg·m²) and C (N·m·s).
    g_out : (3,) array
        Receives G, N·m.
    js_out, jsd_out : (3, 3) arrays
        Receive J_sigma and its time derivative along ``xd``.
    """
    q_cols, e_cols, ed_cols, omega = euler_terms(x, xd)
    gravity = (p[41], p[42], p[43])
    com_mp = combine3((p[29], p[30], p[31]), q_cols)
    acc = body_terms(q_cols, p[32:41], p[28], com_mp, omega, e_cols, ed_cols, gravity)
    for i in range(3):
        lk = limb(p, i, q_cols, e_cols, ed_cols, omega, xd)
        if lk[0] != OK:
            return lk[0], i
        u, w = lk[3], lk[4]
        sigma, rho = lk[11], lk[13]
        omega_p = scale(-dot(sigma, xd), u)
        omega_d = axpy(dot(rho, xd), w, omega_p)
        _, com_p, _, _, frame_d, com_d, jw_d, jwd_d = limb_bodies(p, lk, omega_p, omega_d)
        acc = add_terms(acc, rotor_terms(p[84], p[6], u, com_p, sigma, lk[12], gravity))
        acc = add_terms(
            acc, body_terms(frame_d, p[19:28], p[17], com_d, omega_d, jw_d, jwd_d, gravity)
        )
        for k in range(3):
            js_out[i, k] = sigma[k]
            jsd_out[i, k] = lk[12][k]
    m, c, g = acc
    m_rows = ((m[0], m[1], m[2]), (m[1], m[3], m[4]), (m[2], m[4], m[5]))
    # tau = J_sigma^-T (...) since J^T AT = J_sigma^T: row r of J_sigma^-T is column r of inv.
    inv_cols = inverse_columns(js_out)
    for r in range(3):
        col = inv_cols[r]
        for k in range(3):
            h_out[r, k] = col[0] * m_rows[0][k] + col[1] * m_rows[1][k] + col[2] * m_rows[2][k]
            c_out[r, k] = col[0] * c[0][k] + col[1] * c[1][k] + col[2] * c[2][k]
        g_out[r] = dot(col, g)
    return OK, -1


@_jit
def accelerations(p, x, xd, tau, moment, xdd_out):
    """xddot of H xddot + C xdot + G = tau + J_a^-T moment (rspm-model.md §5).

    J_a^-T = J_sigma^-T E^T. Returns (status, limb) like ``dynamics_into``; NaN where H is
    singular.

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xd : (3,) array
        Euler-angle rates, rad/s.
    tau : (3,) array
        Total joint torque, N·m.
    moment : (3,) array
        External moment on the MP about O, world frame, N·m.
    xdd_out : (3,) array
        Receives xddot, rad/s².
    """
    return accelerations_jacobian(p, x, xd, tau, moment, xdd_out, np.empty((3, 3)))


@_jit
def accelerations_jacobian(p, x, xd, tau, moment, xdd_out, js_out):
    """``accelerations``, and J_sigma at x into ``js_out`` (for a conditioning check).

    Parameters
    ----------
    p, x, xd, tau, moment, xdd_out
        As ``accelerations``.
    js_out : (3, 3) array
        Receives J_sigma at x.
    """
    h, c, g = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    jsd = np.empty((3, 3))
    status, limb_index = dynamics_into(p, x, xd, h, c, g, js_out, jsd)
    if status != OK:
        return status, limb_index
    _, e_cols, _, _ = euler_terms(x, xd)
    e_t_moment = (dot(e_cols[0], moment), dot(e_cols[1], moment), dot(e_cols[2], moment))
    js_inv_cols = inverse_columns(js_out)  # row r of J_sigma^-T is column r of J_sigma^-1
    h_inv_cols = inverse_columns(h)
    rhs = np.empty(3)
    for r in range(3):
        rhs[r] = (
            tau[r]
            + dot(js_inv_cols[r], e_t_moment)
            - (c[r, 0] * xd[0] + c[r, 1] * xd[1] + c[r, 2] * xd[2])
            - g[r]
        )
    for r in range(3):
        xdd_out[r] = (
            h_inv_cols[0][r] * rhs[0] + h_inv_cols[1][r] * rhs[1] + h_inv_cols[2][r] * rhs[2]
        )
    return OK, -1


@_jit
def inertia_rate(h, c, js, jsd):
    """dH/dt along xdot: J_sigma^-T (C_x + C_x^T - J_sigma_dot^T H), C_x = J_sigma^T C (with
    M_x = J_sigma^T H = J^T M J, dM_x/dt = C_x + C_x^T, the angular blocks of dM/dt being
    Omega I - I Omega).

    Parameters
    ----------
    h, c : (3, 3) arrays
        H and C (Eq. (35)) at one state (x, xdot).
    js, jsd : (3, 3) arrays
        J_sigma there and its time derivative along xdot.
    """
    c_x = js.T @ c
    return np.linalg.solve(js.T, c_x + c_x.T - jsd.T @ h)


@_jit
def dynamics_batch(p, xs, xds, h_out, c_out, g_out, js_out, jsd_out, status_out, limb_out):
    """``dynamics_into`` for each state; ``status_out[s]`` (a ``Status`` value) and
    ``limb_out[s]`` (the failing limb, -1 when OK) per state. Returns the first failing
    state's index, or -1.

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    xs, xds : (N, 3) arrays
        Orientations, rad, and Euler-angle rates, rad/s, one state a row.
    h_out, c_out : (N, 3, 3) arrays
        Receive H and C per state.
    g_out : (N, 3) array
        Receives G per state.
    js_out, jsd_out : (N, 3, 3) arrays
        Receive J_sigma and its rate per state.
    status_out, limb_out : (N,) int64 arrays
        Receive each state's status and failing limb.
    """
    first_bad = -1
    for s in range(xs.shape[0]):
        status, limb_index = dynamics_into(
            p, xs[s], xds[s], h_out[s], c_out[s], g_out[s], js_out[s], jsd_out[s]
        )
        status_out[s] = status
        limb_out[s] = limb_index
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

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    x : (3,) array
        MP orientation (phi, theta, psi), rad.
    xd : (3,) array
        Euler-angle rates, rad/s.
    ints, vecs, mats, bodies : arrays
        Receive the quantities above (int64 for ``ints``). On a failure ``ints`` names the
        limb, and of the limbs only those before it are written (and its Theta and ratio).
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
        (status, ratio, cos_sin, u, w, v, v0, _, t, n, j_theta,
         sigma, sigma_dot, rho, rho_dot) = lk[:15]  # fmt: skip
        zeta, zeta_dot = zeta_rows(lk)
        vecs[0, i], vecs[1, i] = math.atan2(cos_sin[1], cos_sin[0]), ratio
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
def theta_batch(p, xs, theta_out, jtheta_out, js_out, status_out, limb_out):
    """Actuated angles, J_theta,ii and J_sigma of many orientations; per state a ``Status``
    value and the last failing limb (-1 when OK).

    Parameters
    ----------
    p : array
        The packed parameters (``RobotParams.packed``).
    xs : (N, 3) array
        Orientations (phi, theta, psi), rad, one a row.
    theta_out, jtheta_out : (N, 3) arrays
        Receive Theta_i (rad) and J_theta,ii per limb; NaN for a limb without a root.
    js_out : (N, 3, 3) array
        Receives J_sigma per state (a NaN row for a limb without a root).
    status_out, limb_out : (N,) int64 arrays
        Receive each state's status and last failing limb.
    """
    zero = (0.0, 0.0, 0.0)
    for s in range(xs.shape[0]):
        q_cols, e_cols, _, _ = euler_terms(xs[s], zero)
        status_out[s] = OK
        limb_out[s] = -1
        for i in range(3):
            u, a, b = actuated_axis(p, i)
            v, _ = platform_axis(p, i, q_cols)
            ct, st, _, status = solve_theta(p, u, a, b, v)
            theta_out[s, i] = math.atan2(st, ct)
            if status != OK:
                status_out[s] = status
                limb_out[s] = i
                jtheta_out[s, i] = math.nan
                js_out[s, i, :] = math.nan
                continue
            w = axpy(p[44], u, scale(p[45], axpy(ct, a, scale(st, b))))
            j_theta = dot(cross(w, u), v)
            n = cross(w, v)
            jtheta_out[s, i] = j_theta
            for k in range(3):
                js_out[s, i, k] = dot(n, e_cols[k]) / j_theta


# -- the prototype's sensor: the MP along one serial chain of joints --------------------------
@_jit
def rotate(axis, c, s, a):
    """Rodrigues: ``a`` turned about the unit ``axis`` by the angle of cosine c and sine s.

    Parameters
    ----------
    axis : 3-tuple
        The rotation's axis, unit length.
    c, s : float
        Cosine and sine of the angle (right-handed about ``axis``).
    a : 3-tuple
        The vector to turn.
    """
    return axpy(1.0 - c, scale(dot(axis, a), axis), axpy(s, cross(axis, a), scale(c, a)))


@_jit
def chain_pose(axes, q, qd):
    """Columns of R_WM = Rot(a_1, q_1) Rot(a_2, q_2) Rot(a_3, q_3) and omega of the MP.

    ``axes`` (3, 3): the joint axes a_k in the world at q = 0 (one row a joint), each fixed in
    the parent of its joint; omega = a_1 qd_1 + R_1 a_2 qd_2 + R_1 R_2 a_3 qd_3.

    Parameters
    ----------
    axes : (3, 3) array
        The unit joint axes, one a row.
    q : 3-tuple
        The joint angles, rad.
    qd : 3-tuple
        The joint rates, rad/s.

    Returns
    -------
    columns : three 3-tuples
        The columns of R_WM.
    omega : 3-tuple
        The MP's angular velocity, world frame, rad/s.
    """
    a1 = (axes[0, 0], axes[0, 1], axes[0, 2])
    a2 = (axes[1, 0], axes[1, 1], axes[1, 2])
    a3 = (axes[2, 0], axes[2, 1], axes[2, 2])
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c3, s3 = math.cos(q[2]), math.sin(q[2])
    b2 = rotate(a1, c1, s1, a2)  # R_1 a_2
    b3 = rotate(a1, c1, s1, rotate(a2, c2, s2, a3))  # R_1 R_2 a_3
    omega = axpy(qd[0], a1, axpy(qd[1], b2, scale(qd[2], b3)))
    e0 = rotate(a1, c1, s1, rotate(a2, c2, s2, rotate(a3, c3, s3, (1.0, 0.0, 0.0))))
    e1 = rotate(a1, c1, s1, rotate(a2, c2, s2, rotate(a3, c3, s3, (0.0, 1.0, 0.0))))
    e2 = rotate(a1, c1, s1, rotate(a2, c2, s2, rotate(a3, c3, s3, (0.0, 0.0, 1.0))))
    return (e0, e1, e2), omega


@_jit
def chain_state_into(axes, state, q_index, v_index, out):
    """(x, xdot) of the MP into ``out`` (6,) from a plant state vector along one chain.

    x = XYZ Euler angles of R_WM (``euler_from_columns``), xdot = E(x)^-1 omega
    (``euler_rates``).

    Parameters
    ----------
    axes : (3, 3) array
        The chain's unit joint axes in the world at q = 0, one a row (``chain_pose``).
    state : (n,) array
        A plant's state vector (q, v).
    q_index, v_index : (3,) int arrays
        Where the chain's three joint angles (rad) and rates (rad/s) are in ``state``, in
        the order of ``axes``.
    out : (6,) array
        Receives (x, xdot), rad and rad/s.
    """
    q = (state[q_index[0]], state[q_index[1]], state[q_index[2]])
    qd = (state[v_index[0]], state[v_index[1]], state[v_index[2]])
    columns, omega = chain_pose(axes, q, qd)
    phi, theta, psi = euler_from_columns(columns)
    phi_dot, theta_dot, psi_dot = euler_rates(phi, theta, omega)
    out[0] = phi
    out[1] = theta
    out[2] = psi
    out[3] = phi_dot
    out[4] = theta_dot
    out[5] = psi_dot


@_jit
def euler_from_columns(columns):
    """XYZ Euler angles (phi, theta, psi) of the rotation with columns ``columns`` = (c0, c1,
    c2), Q = Rx(phi) Ry(theta) Rz(psi) (rspm-model.md §1).

    Q = [[c2 c3, -c2 s3, s2], [., ., -s1 c2], [., ., c1 c2]], so theta = atan2(Q02,
    hypot(Q00, Q01)) in [-pi/2, pi/2], phi = atan2(-Q12, Q22), psi = atan2(-Q01, Q00).
    """
    c0, c1, c2 = columns
    phi = math.atan2(-c2[1], c2[2])
    theta = math.atan2(c2[0], math.hypot(c0[0], c1[0]))
    psi = math.atan2(-c1[0], c0[0])
    return phi, theta, psi


@_jit
def euler_rates(phi, theta, omega):
    """xdot = E(x)^-1 omega (Eq. (10)) in closed form, omega the MP's angular velocity in
    the world frame: with E = [e_x, Rx(phi) e_y, Rx(phi) Ry(theta) e_z], omega = (phidot +
    s2 psidot, c1 thetadot - s1 c2 psidot, s1 thetadot + c1 c2 psidot). Singular only at
    theta = ±90°, far outside the workspace.

    Parameters
    ----------
    phi, theta : float
        The first two Euler angles of x, rad (E does not depend on psi).
    omega : 3-tuple
        The MP's angular velocity, world frame, rad/s.

    Returns
    -------
    tuple of float
        (phidot, thetadot, psidot), rad/s.
    """
    s1, k1 = math.sin(phi), math.cos(phi)
    psi_dot = (k1 * omega[2] - s1 * omega[1]) / math.cos(theta)
    return omega[0] - math.sin(theta) * psi_dot, k1 * omega[1] + s1 * omega[2], psi_dot

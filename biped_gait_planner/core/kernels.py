"""
Compiled loops of the 3D robot (numba): leg IK, link frames, reaction, torques, support hull.

:mod:`.body3d` describes the robot and what these loops compute; here they run over a whole
batch of samples in machine code. Each sample's recursion runs in a scratch of one sample's
link frames (a few kB, in cache): only what the caller asks for is written out, which on
this machine saves more than the arithmetic (first touches of fresh memory cost ~1 ms per
MB). Every expression keeps the order of operations of the element-wise numpy code it
replaced (``R u`` is ``R[:, 0] u_0 + R[:, 1] u_1 + R[:, 2] u_2``, left to right), and numba
contracts nothing into fused multiply-adds without ``fastmath``: the frames, reaction and
torques are those of that code bit for bit; the leg IK differs from it by the last bits of
libm's arccos, arcsin and atan2 against numpy's own (joint angles within 5e-13 rad on the
default walk). Every process runs this same code, so plans are equal bit for bit between the
node and its planning worker.

Layout: sample first: jets (n, ..., 3) of (value, rate, acceleration), link vectors
(links, 3), rotations (links, 3, 3). The tree (:class:`~.body3d.TreeArrays`): joint j's
parent is link ``parent[j]``, its child link j + 1 (link 0 the pelvis); ``k_axis[j]`` is k
for a coordinate axis +-e_k, -1 for another axis (Rodrigues, with ``skew`` and ``skew2 =
skew @ skew``), -2 for a fixed joint. The machine code is cached beside this file
(``cache=True``, or in numba's user cache where the package is read-only): only the first
process compiles (seconds); the others load it (numba's own start-up, a few tenths of a
second once per process). The loops release the GIL (``nogil``): the node's stream thread
runs while a plan computes.
"""

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline='always')
def _rotate(r, out, k_axis, axis, skew, skew2, q):   # pragma: no cover (compiled)
    """Write ``R E(q)`` into ``out`` (3, 3): E turns by ``q`` about the unit ``axis``."""
    sn, c = np.sin(q), np.cos(q)
    if k_axis >= 0:   # +-e_k: E mixes the two other columns only
        i, j = (k_axis + 1) % 3, (k_axis + 2) % 3
        sn = sn * axis[k_axis]
        for a in range(3):
            ri, rj = r[a, i], r[a, j]
            out[a, k_axis] = r[a, k_axis]
            out[a, i] = c * ri + sn * rj
            out[a, j] = c * rj - sn * ri
        return
    for b in range(3):   # Rodrigues: E = 1 + sin q K + (1 - cos q) K^2
        e0 = (1.0 if b == 0 else 0.0) + sn * skew[0, b] + (1.0 - c) * skew2[0, b]
        e1 = (1.0 if b == 1 else 0.0) + sn * skew[1, b] + (1.0 - c) * skew2[1, b]
        e2 = (1.0 if b == 2 else 0.0) + sn * skew[2, b] + (1.0 - c) * skew2[2, b]
        for a in range(3):
            out[a, b] = r[a, 0] * e0 + r[a, 1] * e1 + r[a, 2] * e2


@numba.njit(cache=True, nogil=True, inline='always')
def _forward(s, parent, origin, k_axis, axis, skew, skew2, base, pitch, yaw, turning, q,
             p, v, acc, r, w, dw):   # pragma: no cover (compiled)
    """
    Write sample ``s``'s link frames into ``p``, ``v``, ``acc``, ``w``, ``dw`` and ``r``.

    ``base`` (n, 3, 3) is the pelvis origin's position, velocity and acceleration (each x,
    y, z); ``pitch`` and ``yaw`` (n, 3) the pelvis angles' jets (the yaw turned first, used
    when ``turning``); ``q`` (n, joints, 3) each joint's angle jet (unused for a fixed one).
    """
    eye = np.eye(3)
    zero3 = np.zeros((3, 3))
    for a in range(3):
        p[0, a], v[0, a], acc[0, a] = base[s, 0, a], base[s, 1, a], base[s, 2, a]
    pd, pdd = pitch[s, 1], pitch[s, 2]
    if turning:   # R = Rz(yaw) Ry(pitch): the pitch axis is y turned by the yaw
        turned = np.empty((3, 3))
        _rotate(eye, turned, 2, eye[2], zero3, zero3, yaw[s, 0])
        yd, ydd = yaw[s, 1], yaw[s, 2]
        u0, u1, u2 = turned[0, 1], turned[1, 1], turned[2, 1]
        z0, z1, z2 = yd * 0.0, yd * 0.0, yd * 1.0
        w[0, 0], w[0, 1], w[0, 2] = z0 + pd * u0, z1 + pd * u1, z2 + pd * u2
        sp0, sp1, sp2 = z1 * u2 - z2 * u1, z2 * u0 - z0 * u2, z0 * u1 - z1 * u0
        dw[0, 0] = ydd * 0.0 + pdd * u0 + pd * sp0
        dw[0, 1] = ydd * 0.0 + pdd * u1 + pd * sp1
        dw[0, 2] = ydd * 1.0 + pdd * u2 + pd * sp2
        _rotate(turned, r[0], 1, eye[1], zero3, zero3, pitch[s, 0])
    else:
        w[0, 0], w[0, 1], w[0, 2] = pd * 0.0, pd * 1.0, pd * 0.0
        dw[0, 0], dw[0, 1], dw[0, 2] = pdd * 0.0, pdd * 1.0, pdd * 0.0
        _rotate(eye, r[0], 1, eye[1], zero3, zero3, pitch[s, 0])
    for j in range(len(parent)):
        c, m = j + 1, parent[j]
        rm = r[m]
        ar0, ar1, ar2, wa0, wa1, wa2, a0, a1, a2 = _carried(m, origin[j], acc, rm, w, dw)
        w0, w1, w2 = w[m, 0], w[m, 1], w[m, 2]
        d0, d1, d2 = dw[m, 0], dw[m, 1], dw[m, 2]
        p[c, 0], p[c, 1], p[c, 2] = p[m, 0] + ar0, p[m, 1] + ar1, p[m, 2] + ar2
        v[c, 0], v[c, 1], v[c, 2] = v[m, 0] + wa0, v[m, 1] + wa1, v[m, 2] + wa2
        acc[c, 0], acc[c, 1], acc[c, 2] = a0, a1, a2
        if k_axis[j] == -2:   # fixed: the child turns with its parent
            for a in range(3):
                w[c, a], dw[c, a] = w[m, a], dw[m, a]
                for b in range(3):
                    r[c, a, b] = rm[a, b]
            continue
        x0, x1, x2 = axis[j, 0], axis[j, 1], axis[j, 2]
        u0 = rm[0, 0] * x0 + rm[0, 1] * x1 + rm[0, 2] * x2
        u1 = rm[1, 0] * x0 + rm[1, 1] * x1 + rm[1, 2] * x2
        u2 = rm[2, 0] * x0 + rm[2, 1] * x1 + rm[2, 2] * x2
        qd, qdd = q[s, j, 1], q[s, j, 2]
        w[c, 0], w[c, 1], w[c, 2] = w0 + qd * u0, w1 + qd * u1, w2 + qd * u2
        dw[c, 0] = d0 + qdd * u0 + qd * (w1 * u2 - w2 * u1)
        dw[c, 1] = d1 + qdd * u1 + qd * (w2 * u0 - w0 * u2)
        dw[c, 2] = d2 + qdd * u2 + qd * (w0 * u1 - w1 * u0)
        _rotate(rm, r[c], k_axis[j], axis[j], skew[j], skew2[j], q[s, j, 0])


@numba.njit(cache=True, nogil=True, inline='always')
def _carried(m, o, acc, rm, w, dw):   # pragma: no cover (compiled)
    """
    Return R o, w x R o and the acceleration of the point at ``o`` (its frame) of link m.

    a = a_m + w' x R o + w x (w x R o): a child's origin, a link's centre of mass.
    """
    o0, o1, o2 = o[0], o[1], o[2]
    ar0 = rm[0, 0] * o0 + rm[0, 1] * o1 + rm[0, 2] * o2
    ar1 = rm[1, 0] * o0 + rm[1, 1] * o1 + rm[1, 2] * o2
    ar2 = rm[2, 0] * o0 + rm[2, 1] * o1 + rm[2, 2] * o2
    w0, w1, w2 = w[m, 0], w[m, 1], w[m, 2]
    d0, d1, d2 = dw[m, 0], dw[m, 1], dw[m, 2]
    wa0, wa1, wa2 = w1 * ar2 - w2 * ar1, w2 * ar0 - w0 * ar2, w0 * ar1 - w1 * ar0
    a0 = acc[m, 0] + (d1 * ar2 - d2 * ar1) + (w1 * wa2 - w2 * wa1)
    a1 = acc[m, 1] + (d2 * ar0 - d0 * ar2) + (w2 * wa0 - w0 * wa2)
    a2 = acc[m, 2] + (d0 * ar1 - d1 * ar0) + (w0 * wa1 - w1 * wa0)
    return ar0, ar1, ar2, wa0, wa1, wa2, a0, a1, a2


@numba.njit(cache=True, nogil=True, inline='always')
def _link_wrench(i, mk, com, ii, gravity, p, acc, r, w, dw, out):   # pragma: no cover
    """
    Write link ``i``'s force f, moment c x f and spin R (I b' + b x I b) into ``out`` (3, 3).

    ``mk``, ``com`` and ``ii`` are its mass, centre of mass and inertia (its frame);
    b = R^T w and b' = R^T w' are its body rates.
    """
    ri = r[i]
    ar0, ar1, ar2, _, _, _, a0, a1, a2 = _carried(i, com, acc, ri, w, dw)
    w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
    d0, d1, d2 = dw[i, 0], dw[i, 1], dw[i, 2]
    c0, c1, c2 = p[i, 0] + ar0, p[i, 1] + ar1, p[i, 2] + ar2
    f0, f1, f2 = mk * (a0 + 0.0), mk * (a1 + 0.0), mk * (a2 + gravity)
    out[0, 0], out[0, 1], out[0, 2] = f0, f1, f2
    out[1, 0], out[1, 1], out[1, 2] = c1 * f2 - c2 * f1, c2 * f0 - c0 * f2, c0 * f1 - c1 * f0
    b0 = ri[0, 0] * w0 + ri[1, 0] * w1 + ri[2, 0] * w2
    b1 = ri[0, 1] * w0 + ri[1, 1] * w1 + ri[2, 1] * w2
    b2 = ri[0, 2] * w0 + ri[1, 2] * w1 + ri[2, 2] * w2
    e0 = ri[0, 0] * d0 + ri[1, 0] * d1 + ri[2, 0] * d2
    e1 = ri[0, 1] * d0 + ri[1, 1] * d1 + ri[2, 1] * d2
    e2 = ri[0, 2] * d0 + ri[1, 2] * d1 + ri[2, 2] * d2
    ib0 = ii[0, 0] * b0 + ii[0, 1] * b1 + ii[0, 2] * b2
    ib1 = ii[1, 0] * b0 + ii[1, 1] * b1 + ii[1, 2] * b2
    ib2 = ii[2, 0] * b0 + ii[2, 1] * b1 + ii[2, 2] * b2
    s0 = (ii[0, 0] * e0 + ii[0, 1] * e1 + ii[0, 2] * e2) + (b1 * ib2 - b2 * ib1)
    s1 = (ii[1, 0] * e0 + ii[1, 1] * e1 + ii[1, 2] * e2) + (b2 * ib0 - b0 * ib2)
    s2 = (ii[2, 0] * e0 + ii[2, 1] * e1 + ii[2, 2] * e2) + (b0 * ib1 - b1 * ib0)
    out[2, 0] = ri[0, 0] * s0 + ri[0, 1] * s1 + ri[0, 2] * s2
    out[2, 1] = ri[1, 0] * s0 + ri[1, 1] * s1 + ri[1, 2] * s2
    out[2, 2] = ri[2, 0] * s0 + ri[2, 1] * s1 + ri[2, 2] * s2


@numba.njit(cache=True, nogil=True)
def link_frames(parent, origin, k_axis, axis, skew, skew2, base, pitch, yaw, turning,
                q):   # pragma: no cover (compiled)
    """Return every link's frames p, v, a, w, w' (n, links, 3) and R (n, links, 3, 3)."""
    n, links = base.shape[0], len(parent) + 1
    p = np.empty((n, links, 3))
    v = np.empty((n, links, 3))
    acc = np.empty((n, links, 3))
    r = np.empty((n, links, 3, 3))
    w = np.empty((n, links, 3))
    dw = np.empty((n, links, 3))
    for s in range(n):
        _forward(s, parent, origin, k_axis, axis, skew, skew2, base, pitch, yaw, turning, q,
                 p[s], v[s], acc[s], r[s], w[s], dw[s])
    return p, v, acc, r, w, dw


@numba.njit(cache=True, nogil=True)
def wrench(parent, origin, k_axis, axis, skew, skew2, base, pitch, yaw, turning, q,
           mass_index, mass, com, inertia, gravity):   # pragma: no cover (compiled)
    """
    Return the ground reaction (force, moment about the origin), each (n, 3), of the motion.

    The massive links (``mass_index``: their frames) in their order: the force is the sum of
    their f, the moment the sum of (c x f + spin), added in that order.
    """
    n, links = base.shape[0], len(parent) + 1
    p, v, acc = np.empty((links, 3)), np.empty((links, 3)), np.empty((links, 3))
    r, w, dw = np.empty((links, 3, 3)), np.empty((links, 3)), np.empty((links, 3))
    part = np.empty((3, 3))
    force, moment = np.zeros((n, 3)), np.zeros((n, 3))
    for s in range(n):
        _forward(s, parent, origin, k_axis, axis, skew, skew2, base, pitch, yaw, turning, q,
                 p, v, acc, r, w, dw)
        for k in range(len(mass_index)):
            _link_wrench(mass_index[k], mass[k], com[k], inertia[k], gravity, p, acc, r, w, dw,
                         part)
            for a in range(3):
                force[s, a] = force[s, a] + part[0, a]
                moment[s, a] = moment[s, a] + part[1, a] + part[2, a]
    return force, moment


@numba.njit(cache=True, nogil=True)
def torques(parent, origin, k_axis, axis, skew, skew2, base, pitch, yaw, turning, q,
            mass_index, mass, com, inertia, gravity, ground_index,
            ground):   # pragma: no cover (compiled)
    """
    Return each joint's torque (n, joints) given the ground's wrench on links (0 if fixed).

    ``ground`` (n, len(ground_index), 2, 3) is the force and moment about the origin the
    ground exerts on the links ``ground_index``. The backward pass: what a joint's child's
    subtree needs, (F, M), less the ground's share there; the torque is u . (M - p x F), u
    the joint's axis and p its origin (the child's frame), in the world.
    """
    n, links, joints = base.shape[0], len(parent) + 1, len(parent)
    p, v, acc = np.empty((links, 3)), np.empty((links, 3)), np.empty((links, 3))
    r, w, dw = np.empty((links, 3, 3)), np.empty((links, 3)), np.empty((links, 3))
    sub = np.empty((links, 2, 3))
    has = np.empty(links, dtype=np.bool_)
    part = np.empty((3, 3))
    out = np.zeros((n, joints))
    for s in range(n):
        _forward(s, parent, origin, k_axis, axis, skew, skew2, base, pitch, yaw, turning, q,
                 p, v, acc, r, w, dw)
        has[:] = False
        for k in range(len(mass_index)):
            i = mass_index[k]
            _link_wrench(i, mass[k], com[k], inertia[k], gravity, p, acc, r, w, dw, part)
            for a in range(3):
                sub[i, 0, a], sub[i, 1, a] = part[0, a], part[1, a] + part[2, a]
            has[i] = True
        for g in range(len(ground_index)):
            i = ground_index[g]
            for a in range(3):
                own_f = sub[i, 0, a] if has[i] else 0.0
                own_m = sub[i, 1, a] if has[i] else 0.0
                sub[i, 0, a], sub[i, 1, a] = own_f - ground[s, g, 0, a], own_m - ground[s, g, 1, a]
            has[i] = True
        for j in range(joints - 1, -1, -1):
            c, m = j + 1, parent[j]
            if not has[c]:
                continue
            f0, f1, f2 = sub[c, 0, 0], sub[c, 0, 1], sub[c, 0, 2]
            if k_axis[j] != -2:
                m0 = sub[c, 1, 0] - (p[c, 1] * f2 - p[c, 2] * f1)
                m1 = sub[c, 1, 1] - (p[c, 2] * f0 - p[c, 0] * f2)
                m2 = sub[c, 1, 2] - (p[c, 0] * f1 - p[c, 1] * f0)
                x0, x1, x2 = axis[j, 0], axis[j, 1], axis[j, 2]
                rc = r[c]
                u0 = rc[0, 0] * x0 + rc[0, 1] * x1 + rc[0, 2] * x2
                u1 = rc[1, 0] * x0 + rc[1, 1] * x1 + rc[1, 2] * x2
                u2 = rc[2, 0] * x0 + rc[2, 1] * x1 + rc[2, 2] * x2
                out[s, j] = u0 * m0 + u1 * m1 + u2 * m2
            for b in range(2):
                for a in range(3):
                    own = sub[m, b, a] if has[m] else 0.0
                    sub[m, b, a] = own + sub[c, b, a]
            has[m] = True
    return out


# Second-order jets (value, rate, acceleration) of one sample (:mod:`.jet`): a product
# (uv)'' = u'' v + 2 u' v' + u v'', f(u)'' = f'' u'^2 + f' u'' (the chain rule); a difference
# is the sum with the negation, as the numpy jets had it.

@numba.njit(cache=True, nogil=True, inline='always')
def _jadd(a, b):   # pragma: no cover (compiled)
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@numba.njit(cache=True, nogil=True, inline='always')
def _jaddc(a, c):   # pragma: no cover (compiled)
    return a[0] + c, a[1], a[2]


@numba.njit(cache=True, nogil=True, inline='always')
def _jneg(a):   # pragma: no cover (compiled)
    return -a[0], -a[1], -a[2]


@numba.njit(cache=True, nogil=True, inline='always')
def _jsub(a, b):   # pragma: no cover (compiled)
    return a[0] + -b[0], a[1] + -b[1], a[2] + -b[2]


@numba.njit(cache=True, nogil=True, inline='always')
def _jmul(a, b):   # pragma: no cover (compiled)
    return (a[0] * b[0], a[1] * b[0] + a[0] * b[1],
            a[2] * b[0] + 2.0 * a[1] * b[1] + a[0] * b[2])


@numba.njit(cache=True, nogil=True, inline='always')
def _jscale(a, c):   # pragma: no cover (compiled)
    return a[0] * c, a[1] * c, a[2] * c


@numba.njit(cache=True, nogil=True, inline='always')
def _jchain(u, f0, f1, f2):   # pragma: no cover (compiled)
    return f0, f1 * u[1], f2 * u[1] * u[1] + f1 * u[2]


@numba.njit(cache=True, nogil=True, inline='always')
def _jsincos(u):   # pragma: no cover (compiled)
    """Return the jets of sin u and cos u (one sine and one cosine of the value)."""
    s, c = np.sin(u[0]), np.cos(u[0])
    return _jchain(u, s, c, -s), _jchain(u, c, -s, -c)


@numba.njit(cache=True, nogil=True, inline='always')
def _jsqrt(u):   # pragma: no cover (compiled)
    r = np.sqrt(u[0])
    return _jchain(u, r, 0.5 / r, -0.25 / (r * r * r))


@numba.njit(cache=True, nogil=True, inline='always')
def _jarc(u, sine):   # pragma: no cover (compiled)
    """Return arcsin u (``sine``) or arccos u: NaN outside [-1, 1]."""
    x = u[0] if abs(u[0]) <= 1.0 else np.nan
    s = np.sqrt(1.0 - u[0] * u[0])
    if sine:
        return _jchain(u, np.arcsin(x), 1.0 / s, u[0] / (s * s * s))
    return _jchain(u, np.arccos(x), -1.0 / s, -u[0] / (s * s * s))


@numba.njit(cache=True, nogil=True, inline='always')
def _jatan2(y, x):   # pragma: no cover (compiled)
    n = x[0] * y[1] - y[0] * x[1]
    dn = x[0] * y[2] - y[0] * x[2]
    q = x[0] * x[0] + y[0] * y[0]
    dq = 2.0 * (x[0] * x[1] + y[0] * y[1])
    return np.arctan2(y[0], x[0]), n / q, (dn * q - n * dq) / (q * q)


@numba.njit(cache=True, nogil=True)
def leg_ik(hip, ankle, foot_pitch, heading, pelvis_yaw, turning, offset, thigh,
           shank):   # pragma: no cover (compiled)
    """
    Return one leg's six joint jets (n, 6, 3) in chain order (:func:`~.legs3d.leg_ik_3d`).

    ``hip`` and ``ankle`` (n, 3, 3) are the jets of x, y, z; ``foot_pitch``, ``heading`` and
    ``pelvis_yaw`` (n, 3) jets (the pelvis yaw used when ``turning``); ``offset`` the hip
    joint's y from the hip point.
    """
    n = hip.shape[0]
    out = np.empty((n, 6, 3))
    l1, l2 = thigh, shank
    for s in range(n):
        hx = (hip[s, 0, 0], hip[s, 0, 1], hip[s, 0, 2])
        hy = (hip[s, 1, 0], hip[s, 1, 1], hip[s, 1, 2])
        hz = (hip[s, 2, 0], hip[s, 2, 1], hip[s, 2, 2])
        ax = (ankle[s, 0, 0], ankle[s, 0, 1], ankle[s, 0, 2])
        ay = (ankle[s, 1, 0], ankle[s, 1, 1], ankle[s, 1, 2])
        az = (ankle[s, 2, 0], ankle[s, 2, 1], ankle[s, 2, 2])
        fp = (foot_pitch[s, 0], foot_pitch[s, 1], foot_pitch[s, 2])
        hd = (heading[s, 0], heading[s, 1], heading[s, 2])
        if turning:
            py = (pelvis_yaw[s, 0], pelvis_yaw[s, 1], pelvis_yaw[s, 2])
            sin_py, cos_py = _jsincos(py)
            dx = _jsub(_jadd(hx, _jneg(_jscale(sin_py, offset))), ax)
            dy = _jsub(_jadd(hy, _jscale(cos_py, offset)), ay)
        else:
            dx = _jsub(hx, ax)
            dy = _jsub(_jaddc(hy, offset), ay)
        dz = _jsub(hz, az)
        s_yaw, c_yaw = _jsincos(hd)
        s_p, c_p = _jsincos(fp)
        forward = _jadd(_jmul(c_yaw, dx), _jmul(s_yaw, dy))
        r_y = _jsub(_jmul(c_yaw, dy), _jmul(s_yaw, dx))
        r_x = _jsub(_jmul(c_p, forward), _jmul(s_p, dz))
        r_z = _jadd(_jmul(s_p, forward), _jmul(c_p, dz))
        lateral2 = _jadd(_jmul(r_y, r_y), _jmul(r_z, r_z))
        law = _jaddc(_jadd(_jmul(r_x, r_x), lateral2), -(l1 * l1 + l2 * l2))
        knee = _jarc(_jscale(law, 1.0 / (2.0 * l1 * l2)), False)
        ankle_roll = _jatan2(r_y, r_z)
        sin_k, cos_k = _jsincos(knee)
        lk = _jscale(sin_k, -l1)
        ck = _jaddc(_jscale(cos_k, l1), l2)
        ankle_pitch = _jsub(_jatan2(lk, ck), _jatan2(r_x, _jsqrt(lateral2)))
        b = _jadd(knee, ankle_pitch)
        if turning:
            relative = _jsub(hd, py)
            s_yaw, c_yaw = _jsincos(relative)
        s_r, c_r = _jsincos(ankle_roll)
        s_b, c_b = _jsincos(b)
        m01 = _jsub(_jneg(_jmul(s_yaw, c_r)), _jmul(_jmul(c_yaw, s_p), s_r))
        m11 = _jsub(_jmul(c_yaw, c_r), _jmul(_jmul(s_yaw, s_p), s_r))
        m20 = _jsub(_jmul(_jmul(c_p, c_r), s_b), _jmul(s_p, c_b))
        m22 = _jadd(_jmul(s_p, s_b), _jmul(_jmul(c_p, c_r), c_b))
        joints = (_jatan2(_jneg(m01), m11), _jarc(_jneg(_jmul(c_p, s_r)), True),
                  _jatan2(_jneg(m20), m22), knee, ankle_pitch, ankle_roll)
        for k in range(6):
            for a in range(3):
                out[s, k, a] = joints[k][a]
    return out


@numba.njit(cache=True, nogil=True)
def hull_outside(p: np.ndarray, z: np.ndarray) -> np.ndarray:   # pragma: no cover
    """
    Return how far each point ``z`` (n, 2) lies beyond the convex hull of its ``p`` (n, k, 2).

    Every pair of corners is a candidate edge; an edge of the hull has every corner on one
    side of its line (within 1e-9 m), and the figure is the largest signed distance of the
    point beyond such an edge's line, its normal pointing away from the corners. An edge
    with a NaN corner or of length <= 1e-9 m counts for nothing; -inf without an edge.
    """
    n, k = p.shape[0], p.shape[1]
    out = np.empty(n)
    for s in range(n):
        best = -np.inf
        for i in range(k):
            for j in range(i + 1, k):
                d0, d1 = p[s, j, 0] - p[s, i, 0], p[s, j, 1] - p[s, i, 1]
                length = np.hypot(d0, d1)
                if not length > 1e-9:
                    continue
                nx, ny = d1 / length, -d0 / length
                offset = nx * p[s, i, 0] + ny * p[s, i, 1]
                ahead, behind, finite = -np.inf, np.inf, True
                for c in range(k):
                    side = nx * p[s, c, 0] + ny * p[s, c, 1] - offset
                    if side != side:
                        finite = False
                    ahead, behind = max(ahead, side), min(behind, side)
                if not finite:
                    continue
                beyond = nx * z[s, 0] + ny * z[s, 1] - offset
                if ahead <= 1e-9:
                    value = beyond
                elif behind >= -1e-9:
                    value = -beyond
                else:
                    continue
                if best == best and (value != value or value > best):
                    best = value    # (NaN once a NaN: numpy's max)
        out[s] = best
    return out


def warm_up() -> None:
    """
    Load every loop now, on a one-joint tree and one sample (compiling it if not cached).

    numba holds the GIL while it loads or compiles a loop, a few tenths of a second at a
    process's first call: a process that streams calls this before its stream starts.
    """
    one = np.zeros((1, 3))
    tree = (np.zeros(1, np.int64), one, np.ones(1, np.int64), np.array([[0.0, 1.0, 0.0]]),
            np.zeros((1, 3, 3)), np.zeros((1, 3, 3)))
    motion = (np.zeros((1, 3, 3)), one, one, False, np.zeros((1, 1, 3)))
    masses = (np.zeros(1, np.int64), np.ones(1), one, np.zeros((1, 3, 3)), 9.81)
    link_frames(*tree, *motion)
    wrench(*tree, *motion, *masses)
    torques(*tree, *motion, *masses, np.zeros(1, np.int64), np.zeros((1, 1, 2, 3)))
    leg = np.zeros((1, 3, 3)) + np.array([[0.0], [0.0], [0.6]])
    leg_ik(leg, np.zeros((1, 3, 3)), one, one, one, False, 0.1, 0.3, 0.3)
    hull_outside(np.zeros((1, 3, 2)), np.zeros((1, 2)))

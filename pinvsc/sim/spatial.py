"""Spatial algebra for the compiled rigid-body model (:mod:`pinvsc.sim.rigid`), on tuples of floats.

Spatial vectors are 6-tuples in the world frame: a motion ``(w, u)`` (the
angular part, then the linear velocity of the body point at the world
origin), a force ``(n, f)`` (the moment about the world origin, then the
force). An inertia is 10 numbers in a row of the scratch array: the mass,
the first moment ``h`` (mass x centre of mass) and the rotational inertia
about the origin ``Io`` (xx yy zz xy xz yz); an inertia's rate has the same
layout with a zero mass. numba keeps the tuples in registers. These helpers
are called from compiled code only (``no_cpython_wrapper``: no Python
entry point to compile, a shorter first compilation).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, no_cpython_wrapper=True)
def cross(ax, ay, az, bx, by, bz):
    """The 3-vector cross product ``a x b``."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, no_cpython_wrapper=True)
def motion_cross(a, b):
    """Motion x motion: ``(w1, u1) x (w2, u2) = (w1 x w2, w1 x u2 + u1 x w2)``."""
    w0, w1, w2 = cross(a[0], a[1], a[2], b[0], b[1], b[2])
    p0, p1, p2 = cross(a[0], a[1], a[2], b[3], b[4], b[5])
    r0, r1, r2 = cross(a[3], a[4], a[5], b[0], b[1], b[2])
    return w0, w1, w2, p0 + r0, p1 + r1, p2 + r2


@njit(cache=True, no_cpython_wrapper=True)
def force_cross(a, f):
    """Motion x* force: ``(w, u) x* (n, f) = (w x n + u x f, w x f)``."""
    n0, n1, n2 = cross(a[0], a[1], a[2], f[0], f[1], f[2])
    p0, p1, p2 = cross(a[3], a[4], a[5], f[3], f[4], f[5])
    f0, f1, f2 = cross(a[0], a[1], a[2], f[3], f[4], f[5])
    return n0 + p0, n1 + p1, n2 + p2, f0, f1, f2


@njit(cache=True, no_cpython_wrapper=True)
def dot(a, b):
    """The pairing of a motion and a force (or the dot product of two 6-tuples)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


@njit(cache=True, no_cpython_wrapper=True)
def axpy(s, a, b):
    """``s a + b``."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2], s * a[3] + b[3], s * a[4] + b[4],
            s * a[5] + b[5])


@njit(cache=True, no_cpython_wrapper=True)
def add(a, b):
    """``a + b``."""
    return a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5]


@njit(cache=True, no_cpython_wrapper=True)
def get6(w, j, o):
    """The 6-tuple at ``w[j, o:o + 6]``."""
    return w[j, o], w[j, o + 1], w[j, o + 2], w[j, o + 3], w[j, o + 4], w[j, o + 5]


@njit(cache=True, no_cpython_wrapper=True)
def set6(w, j, o, x):
    """``w[j, o:o + 6] = x``."""
    for i in range(6):
        w[j, o + i] = x[i]


@njit(cache=True, no_cpython_wrapper=True)
def inertia_times(w, j, o, m):
    """The inertia (or inertia rate) at ``w[j, o:o + 10]`` applied to motion ``m``:
    ``(Io w + h x u, mass u - h x w)``."""
    mass, hx, hy, hz = w[j, o], w[j, o + 1], w[j, o + 2], w[j, o + 3]
    xx, yy, zz, xy, xz, yz = w[j, o + 4], w[j, o + 5], w[j, o + 6], w[j, o + 7], w[j, o + 8], w[j, o + 9]
    w0, w1, w2, u0, u1, u2 = m
    a0, a1, a2 = cross(hx, hy, hz, u0, u1, u2)
    b0, b1, b2 = cross(hx, hy, hz, w0, w1, w2)
    return (xx * w0 + xy * w1 + xz * w2 + a0, xy * w0 + yy * w1 + yz * w2 + a1, xz * w0 + yz * w1 + zz * w2 + a2,
            mass * u0 - b0, mass * u1 - b1, mass * u2 - b2)

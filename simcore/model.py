"""The study's flight model (Eqs. 1-13, Appendix A) as compiled, pure functions.

The state is ``y = (x, y, z, u, v, w, phi, theta, psi)`` in the heading-aligned frame (the field
frame turned by the release yaw): position (m), velocity (m/s) and the model's Euler angles
(rad). Forces and the pitching moment are computed in wind axes from the coefficient table;
the spin is constant and gyroscopic precession sets the roll rate
``dphi/dt = -M / (omega (I_xy - I_z))`` about the zero-sideslip x axis, transformed to attitude
rates as the study does (Eq. 13: Euler-angle rates integrated as an angular velocity).

Everything here is ``numba.njit`` so that one right-hand side serves the single-throw
integrator, the batch integrator and scipy's ``solve_ivp`` (via :func:`rhs_scipy`).

Parameter vector ``p`` (float64, length :data:`N_PARAMS`): see the ``P_*`` indices.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Indices into the parameter vector.
P_MASS, P_AREA, P_DIAMETER, P_IXY, P_IZ, P_OMEGA, P_SPIN_SIGN, P_RHO, P_G = range(9)
P_WIND_SPEED, P_WIND_COS, P_WIND_SIN, P_WIND_PROFILE, P_WIND_ZREF, P_WIND_Z0 = range(9, 15)
N_PARAMS = 15
N_STATE = 9

# Status codes of the integrators.
LANDED, TIMED_OUT, TOO_MANY_STEPS = 0, 1, 2


@njit(cache=True, fastmath=False)
def aero(y, p, ta, tcl, tcd, tcm, out):
    """Right-hand side and aerodynamic quantities at state ``y``.

    Parameters
    ----------
    y : ndarray, shape (9,)
        State in the heading-aligned frame.
    p : ndarray, shape (N_PARAMS,)
    ta, tcl, tcd, tcm : ndarray, shape (K,)
        Coefficient table extended to the full circle (alpha in degrees).
    out : ndarray, shape (9,)
        Receives dy/dt.

    Returns
    -------
    alpha, beta : float
        Angle of attack and sideslip, rad.
    drag, lift, moment : float
        N, N, N m.
    roll_rate : float
        rad/s about the zero-sideslip x axis.
    """
    phi, theta, psi = y[6], y[7], y[8]
    # Wind at the disc's height (log law clipped at the ground, or uniform).
    ws = p[P_WIND_SPEED]
    if p[P_WIND_PROFILE] == 1.0 and ws != 0.0:
        z0 = p[P_WIND_Z0]
        zc = y[2] if y[2] > 0.0 else 0.0
        ws = ws * math.log((zc + z0) / z0) / math.log((p[P_WIND_ZREF] + z0) / z0)
    ur = y[3] - ws * p[P_WIND_COS]
    vr = y[4] - ws * p[P_WIND_SIN]
    wr = y[5]

    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    t00 = ct * cp
    t01 = sf * st * cp - cf * sp
    t02 = cf * st * cp + sf * sp
    t10 = ct * sp
    t11 = sf * st * sp + cf * cp
    t12 = cf * st * sp - sf * cp
    t20 = -st
    t21 = sf * ct
    t22 = cf * ct

    # Relative velocity in body axes, sideslip, zero-sideslip axes, angle of attack.
    u2 = t00 * ur + t01 * vr + t02 * wr
    v2 = t10 * ur + t11 * vr + t12 * wr
    w2 = t20 * ur + t21 * vr + t22 * wr
    beta = -math.atan2(v2, u2)
    cb, sb = math.cos(beta), math.sin(beta)
    u3 = cb * u2 - sb * v2
    alpha = -math.atan2(w2, u3)
    ca, sa = math.cos(alpha), math.sin(alpha)

    q = 0.5 * p[P_RHO] * (ur * ur + vr * vr + wr * wr)
    a_deg = math.degrees(alpha)
    cl = np.interp(a_deg, ta, tcl)
    cd = np.interp(a_deg, ta, tcd)
    cm = np.interp(a_deg, ta, tcm)
    area = p[P_AREA]
    drag = q * area * cd
    lift = q * area * cl
    moment = q * area * p[P_DIAMETER] * cm

    # Gravity (0, 0, -m g) in body, zero-sideslip and wind axes.
    m = p[P_MASS]
    mg = -m * p[P_G]
    g2x, g2y, g2z = t02 * mg, t12 * mg, t22 * mg
    g3x = cb * g2x - sb * g2y
    g3y = sb * g2x + cb * g2y
    g3z = g2z
    g4x = ca * g3x - sa * g3z
    g4y = g3y
    g4z = sa * g3x + ca * g3z

    a4x = (-drag + g4x) / m
    a4y = g4y / m
    a4z = (lift + g4z) / m
    # Back to zero-sideslip, body and field axes (transposes of the rotations).
    a3x = ca * a4x + sa * a4z
    a3y = a4y
    a3z = -sa * a4x + ca * a4z
    a2x = cb * a3x + sb * a3y
    a2y = -sb * a3x + cb * a3y
    a2z = a3z

    roll_rate = -p[P_SPIN_SIGN] * moment / (p[P_OMEGA] * (p[P_IXY] - p[P_IZ]))
    r2x = cb * roll_rate
    r2y = -sb * roll_rate

    out[0] = y[3]
    out[1] = y[4]
    out[2] = y[5]
    out[3] = t00 * a2x + t10 * a2y + t20 * a2z
    out[4] = t01 * a2x + t11 * a2y + t21 * a2z
    out[5] = t02 * a2x + t12 * a2y + t22 * a2z
    out[6] = t00 * r2x + t10 * r2y
    out[7] = t01 * r2x + t11 * r2y
    out[8] = t02 * r2x + t12 * r2y
    return alpha, beta, drag, lift, moment, roll_rate


@njit(cache=True)
def rhs(t, y, p, ta, tcl, tcd, tcm):
    """dy/dt of the model, ``f(t, y, params)``; t is unused (the model is autonomous)."""
    out = np.empty(N_STATE)
    aero(y, p, ta, tcl, tcd, tcm, out)
    return out


def rhs_scipy(t, y, p, ta, tcl, tcd, tcm):
    """Adapter of :func:`rhs` for ``scipy.integrate.solve_ivp(..., args=(p, ta, tcl, tcd, tcm))``."""
    return rhs(t, np.asarray(y, dtype=np.float64), p, ta, tcl, tcd, tcm)


# Dormand-Prince 5(4) tableau.
_C2, _C3, _C4, _C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
_E1, _E3, _E4, _E5, _E6, _E7 = (71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200,
                                22 / 525, -1 / 40)


@njit(cache=True)
def _dp_step(y, f, h, p, ta, tcl, tcd, tcm, rtol, atol, ynew, fnew):
    """One Dormand-Prince step from (y, f=dy/dt); fills ynew, fnew; returns the error norm."""
    n = N_STATE
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    tmp = np.empty(n)
    for i in range(n):
        tmp[i] = y[i] + h * _A21 * f[i]
    aero(tmp, p, ta, tcl, tcd, tcm, k2)
    for i in range(n):
        tmp[i] = y[i] + h * (_A31 * f[i] + _A32 * k2[i])
    aero(tmp, p, ta, tcl, tcd, tcm, k3)
    for i in range(n):
        tmp[i] = y[i] + h * (_A41 * f[i] + _A42 * k2[i] + _A43 * k3[i])
    aero(tmp, p, ta, tcl, tcd, tcm, k4)
    for i in range(n):
        tmp[i] = y[i] + h * (_A51 * f[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
    aero(tmp, p, ta, tcl, tcd, tcm, k5)
    for i in range(n):
        tmp[i] = y[i] + h * (_A61 * f[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i]
                             + _A65 * k5[i])
    aero(tmp, p, ta, tcl, tcd, tcm, k6)
    for i in range(n):
        ynew[i] = y[i] + h * (_B1 * f[i] + _B3 * k3[i] + _B4 * k4[i] + _B5 * k5[i]
                              + _B6 * k6[i])
    aero(ynew, p, ta, tcl, tcd, tcm, fnew)
    acc = 0.0
    for i in range(n):
        e = h * (_E1 * f[i] + _E3 * k3[i] + _E4 * k4[i] + _E5 * k5[i] + _E6 * k6[i]
                 + _E7 * fnew[i])
        scale = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        acc += (e / scale) ** 2
    return math.sqrt(acc / n)


@njit(cache=True)
def hermite(y0, f0, y1, f1, h, s, out):
    """Cubic Hermite interpolation on a step of length h at fraction s in [0, 1]."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    for i in range(y0.size):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]


@njit(cache=True)
def _hermite_component(y0, f0, y1, f1, h, s, i):
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * y0[i] + (s3 - 2 * s2 + s) * h * f0[i]
            + (-2 * s3 + 3 * s2) * y1[i] + (s3 - s2) * h * f1[i])


@njit(cache=True)
def _root_in_step(y0, f0, y1, f1, h, i, target):
    """Fraction s in [0, 1] where Hermite component i crosses target (sign change assumed)."""
    lo, hi = 0.0, 1.0
    glo = y0[i] - target
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        g = _hermite_component(y0, f0, y1, f1, h, mid, i) - target
        if (g > 0) == (glo > 0):
            lo, glo = mid, g
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _initial_step(y, f, rtol, atol):
    # Scale by the state's natural time scale (as Hairer's starting-step heuristic).
    d0 = 0.0
    d1 = 0.0
    for i in range(N_STATE):
        sc = atol + rtol * abs(y[i])
        d0 += (y[i] / sc) ** 2
        d1 += (f[i] / sc) ** 2
    d0 = math.sqrt(d0 / N_STATE)
    d1 = math.sqrt(d1 / N_STATE)
    if d0 < 1e-5 or d1 < 1e-5:
        return 1e-4
    return min(0.01 * d0 / d1, 0.05)


@njit(cache=True)
def integrate(y0, p, ta, tcl, tcd, tcm, rtol, atol, t_max, max_steps, store):
    """Adaptive Dormand-Prince integration until the disc centre reaches the ground (z = 0).

    Parameters
    ----------
    y0 : ndarray, shape (9,)
    p : ndarray, shape (N_PARAMS,)
    ta, tcl, tcd, tcm : ndarray, shape (K,)
    rtol, atol : float
    t_max : float
        s; the flight is cut there (status TIMED_OUT).
    max_steps : int
    store : bool
        Keep every accepted step (for a trajectory record) or only the landing state.

    Returns
    -------
    ts : ndarray, shape (M,)
    ys, fs : ndarray, shape (M, 9)
        Accepted steps (state and derivative), the last one the landing state; with
        ``store=False`` only the first and last.
    max_height : float
        m, of the disc centre.
    status : int
        LANDED, TIMED_OUT or TOO_MANY_STEPS.
    """
    cap = max_steps + 2 if store else 2
    ts = np.empty(cap)
    ys = np.empty((cap, N_STATE))
    fs = np.empty((cap, N_STATE))
    y = y0.copy()
    f = np.empty(N_STATE)
    aero(y, p, ta, tcl, tcd, tcm, f)
    ts[0] = 0.0
    ys[0] = y
    fs[0] = f
    ynew = np.empty(N_STATE)
    fnew = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    t = 0.0
    h = _initial_step(y, f, rtol, atol)
    count = 1
    max_height = y[2]
    status = TOO_MANY_STEPS
    if y[2] <= 0.0:
        return ts[:1], ys[:1], fs[:1], max_height, LANDED
    for _ in range(max_steps):
        if t + h > t_max:
            h = t_max - t
        err = _dp_step(y, f, h, p, ta, tcl, tcd, tcm, rtol, atol, ynew, fnew)
        if err > 1.0:
            h *= max(0.2, 0.9 * err ** -0.2)
            continue
        # Accepted: apex and ground crossing inside this step, from the Hermite interpolant.
        if y[5] > 0.0 and ynew[5] <= 0.0:
            s = _root_in_step(y, f, ynew, fnew, h, 5, 0.0)
            zt = _hermite_component(y, f, ynew, fnew, h, s, 2)
            if zt > max_height:
                max_height = zt
        if ynew[2] > max_height:
            max_height = ynew[2]
        landed = ynew[2] <= 0.0
        if landed:
            s = _root_in_step(y, f, ynew, fnew, h, 2, 0.0)
            hermite(y, f, ynew, fnew, h, s, tmp)
            tmp[2] = 0.0
            ynew[:] = tmp
            aero(ynew, p, ta, tcl, tcd, tcm, fnew)
            h = s * h
        t += h
        idx = count if store else 1
        ts[idx] = t
        ys[idx] = ynew
        fs[idx] = fnew
        count = idx + 1
        y[:] = ynew
        f[:] = fnew
        if landed:
            status = LANDED
            break
        if t >= t_max:
            status = TIMED_OUT
            break
        h *= min(10.0, 0.9 * max(err, 1e-10) ** -0.2)
    return ts[:count], ys[:count], fs[:count], max_height, status


@njit(cache=True, parallel=True)
def integrate_batch(y0s, ps, ta, tcl, tcd, tcm, rtol, atol, t_max, max_steps):
    """:func:`integrate` for a batch of throws, in parallel over the batch.

    Returns
    -------
    landing : ndarray, shape (N, 9)
        State at landing (or where the flight was cut).
    flight_time, max_height : ndarray, shape (N,)
    status : ndarray, shape (N,), int
    """
    n = y0s.shape[0]
    landing = np.empty((n, N_STATE))
    flight_time = np.empty(n)
    max_height = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    for k in prange(n):
        ts, ys, fs, mh, st = integrate(y0s[k], ps[k], ta, tcl, tcd, tcm, rtol, atol, t_max,
                                       max_steps, False)
        landing[k] = ys[-1]
        flight_time[k] = ts[-1]
        max_height[k] = mh
        status[k] = st
    return landing, flight_time, max_height, status


@njit(cache=True)
def sample_steps(ts, ys, fs, times):
    """Dense output of stored steps at ``times`` (s, within [ts[0], ts[-1]]), shape (T, 9)."""
    out = np.empty((times.size, N_STATE))
    buf = np.empty(N_STATE)
    j = 0
    for k in range(times.size):
        t = times[k]
        while j < ts.size - 2 and ts[j + 1] < t:
            j += 1
        if ts.size == 1:
            out[k] = ys[0]
            continue
        h = ts[j + 1] - ts[j]
        s = 0.0 if h <= 0 else (t - ts[j]) / h
        s = min(max(s, 0.0), 1.0)
        hermite(ys[j], fs[j], ys[j + 1], fs[j + 1], h, s, buf)
        out[k] = buf
    return out


@njit(cache=True)
def aero_many(ys, p, ta, tcl, tcd, tcm):
    """Aerodynamic quantities at many states: columns alpha, beta, drag, lift, moment, roll_rate."""
    out = np.empty((ys.shape[0], 6))
    buf = np.empty(N_STATE)
    for k in range(ys.shape[0]):
        r = aero(ys[k], p, ta, tcl, tcd, tcm, buf)
        for i in range(6):
            out[k, i] = r[i]
    return out

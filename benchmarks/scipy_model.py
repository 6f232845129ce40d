"""The quarter-ring BVP with scipy.integrate.solve_bvp, as a Python user would write it
without hexatlas: the m segments stacked on [0, 1] (7 m reduced force-free equations plus
one energy component), natural-parameter continuation in T from 0 to pi (each solve
warm-started from the previous solution and its mesh), and the events located by
re-solving: M = 0 by brentq on M(T), M max by a bounded scalar minimisation of -M(T)
(scipy.optimize), U(pi) by the solve at T = pi.

Only the quarter model's data (xi, k0, a, b, Mn, loops) is taken from hexatlas.
Natural-parameter continuation cannot pass a fold in T: on a path with folds it jumps
to another branch (or fails); `run_scipy` reports what it found and the errors show it.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_bvp
from scipy.optimize import brentq, minimize_scalar

TP = 2.0 * math.pi


class ScipyQuarter:
    def __init__(self, model, tol=1e-6, n0=None):
        self.xi = np.asarray(model.xi, float)
        self.k0 = np.asarray(model.k0, float)
        self.a, self.b, self.Mn, self.loops = model.a, model.b, model.Mn, model.loops
        self.m = len(self.xi)
        self.nd = 7 * self.m + 1
        self.U0 = 2.0 * self.Mn ** 2 * self.xi.sum() / self.a
        self.tol = tol
        self.n0 = n0 or 21
        self.nsolves = 0

    # ------------------------------------------------------------------ the BVP
    def fun(self, s, y):
        a, b, Mn = self.a, self.b, self.Mn
        f = np.empty_like(y)
        e = np.zeros(s.shape)
        for j in range(self.m):
            k1, k2, k3, q0, q1, q2, q3 = y[7 * j:7 * j + 7]
            x, kk = self.xi[j], self.k0[j]
            A = TP * a * (k1 - kk) + Mn
            c = math.pi * x
            f[7 * j + 0] = TP * (b - 1.0) * k2 * k3 * x / a
            f[7 * j + 1] = (TP * k1 - A) * k3 * x / b
            f[7 * j + 2] = (A - TP * b * k1) * k2 * x
            f[7 * j + 3] = c * (-q1 * k1 - q2 * k2 - q3 * k3)
            f[7 * j + 4] = c * (q0 * k1 - q3 * k2 + q2 * k3)
            f[7 * j + 5] = c * (q3 * k1 + q0 * k2 - q1 * k3)
            f[7 * j + 6] = c * (-q2 * k1 + q1 * k2 + q0 * k3)
            d = k1 - kk
            e = e + x * (TP * TP * (a * d * d + b * k2 * k2 + k3 * k3) + 2.0 * TP * Mn * d)
        f[-1] = e
        return f

    def bc(self, ya, yb, T):
        m, k0 = self.m, self.k0
        r = [ya[2], ya[4], ya[5], ya[3] ** 2 + ya[6] ** 2 - 1.0]
        for j in range(m - 1):
            o, p = 7 * j, 7 * (j + 1)
            r.append((yb[o] - k0[j]) - (ya[p] - k0[j + 1]))
            r += [yb[o + i] - ya[p + i] for i in range(1, 7)]
        c, s = math.cos(0.5 * T) / math.sqrt(2.0), math.sin(0.5 * T) / math.sqrt(2.0)
        w, x, yy, z = c, c, s, -s
        o = 7 * (m - 1)
        q0, q1, q2, q3 = yb[o + 3:o + 7]
        r += [-x * q0 + w * q1 + z * q2 - yy * q3,
              -yy * q0 - z * q1 + w * q2 + x * q3,
              -z * q0 + yy * q1 - x * q2 + w * q3]
        r.append(ya[-1])
        return np.array(r)

    def planar(self):
        s = np.linspace(0.0, 1.0, self.n0)
        y = np.zeros((self.nd, s.size))
        phi0 = 0.0
        for j in range(self.m):
            ph = phi0 + TP * self.xi[j] * self.k0[j] * s
            y[7 * j] = self.k0[j]
            y[7 * j + 3] = np.cos(0.5 * ph)
            y[7 * j + 4] = np.sin(0.5 * ph)
            phi0 += TP * self.xi[j] * self.k0[j]
        return s, y

    def solve(self, T, guess):
        s, y = guess
        self.nsolves += 1
        sol = solve_bvp(self.fun, lambda ya, yb: self.bc(ya, yb, T), s, y, tol=self.tol,
                        max_nodes=5000)
        if sol.status != 0:
            raise RuntimeError(f"solve_bvp failed at T = {T:.6g}: {sol.message}")
        return sol

    def observe(self, sol):
        yb = sol.y[:, -1]
        M = -4.0 * math.pi * self.loops * yb[7 * (self.m - 1) + 2]
        U = self.loops * (2.0 * yb[-1] + self.U0)
        return M, U


def run_scipy(model, tol=1e-6, nsteps=48):
    """Natural-parameter continuation T = 0 .. pi in `nsteps` equal steps, events by
    re-solving.  Returns dict of the quantities (None where not found) and a status."""
    P = ScipyQuarter(model, tol)
    Ts = np.linspace(0.0, math.pi, nsteps + 1)
    sols, Ms, Us = [], [], []
    guess = P.planar()
    status = "reached_pi"
    for T in Ts:
        try:
            sol = P.solve(T, guess)
        except RuntimeError as exc:
            status = str(exc)
            break
        sols.append(sol)
        M, U = P.observe(sol)
        Ms.append(M)
        Us.append(U)
        guess = (sol.x, sol.y)
    Ts = Ts[:len(sols)]
    Ms, Us = np.array(Ms), np.array(Us)
    out = dict(barrier=None, energy_pi=None, theta_moment_zero=None, moment_max=None,
               status=status, solves=0)
    if len(sols) < 3:
        out["solves"] = P.nsolves
        return out
    U0 = Us[0]
    if status == "reached_pi":
        out["energy_pi"] = float(Us[-1])

    def near(T):
        i = int(np.argmin(np.abs(Ts - T)))
        return sols[i].x, sols[i].y

    def M_of(T):
        return P.observe(P.solve(T, near(T)))

    # M max: the largest interior grid maximum, refined by bounded minimisation of -M(T)
    interior = [i for i in range(1, len(Ms) - 1) if Ms[i] >= Ms[i - 1] and Ms[i] >= Ms[i + 1]]
    imax = max(interior, key=lambda i: Ms[i]) if interior else None
    try:
        if imax is not None:
            r = minimize_scalar(lambda T: -M_of(T)[0], bounds=(Ts[imax - 1], Ts[imax + 1]),
                                method="bounded", options=dict(xatol=max(1e-12, 1e-2 * tol)))
            out["moment_max"] = float(-r.fun)
            # first sign change of M after the maximum (not at T = pi)
            for i in range(imax, len(Ms) - 1):
                if Ms[i] > 0 >= Ms[i + 1] and Ts[i + 1] < math.pi - 1e-12:
                    Tz = brentq(lambda T: M_of(T)[0], Ts[i], Ts[i + 1],
                                xtol=max(1e-14, 1e-3 * tol), rtol=1e-15)
                    out["theta_moment_zero"] = float(Tz)
                    out["barrier"] = float(M_of(Tz)[1] - U0)
                    break
    except RuntimeError as exc:
        out["status"] = f"event: {exc}"
    out["solves"] = P.nsolves
    return out

"""The quarter-ring BVP in AUTO-07p (through the PyPI package bifpy), written from the
model (model.md), independently of hexatlas's solver: only the quarter model's data
(segments xi, k0, stiffness a, b, stored moment Mn, loops) is taken from hexatlas.

Formulation (IPS = 4, a general BVP on [0, 1]):

* the m segments of the quarter are stacked as one system of 7 m ODEs, segment j's
  unknowns (k1, k2, k3, q0, q1, q2, q3) in components 7 j .. 7 j + 6, each mapped to
  s in [0, 1] with its right-hand side multiplied by its length xi_j (the force-free
  reduced Kirchhoff model, model.md);
* boundary conditions (NBC = 7 m + 1): left end k3 = 0, q1 = q2 = 0, q0^2 + q3^2 = 1
  (the rotation g about the tangent is free); joints: k1 - k0 continuous, the other six
  continuous; right end: the vector part of conj(q_target(T)) * q = 0 (3 conditions);
  and M + 4 pi loops k3(1) = 0, which makes the moment M a parameter of the run;
* one integral condition (NINT = 1): U - loops (2 sum_j e_j + 2 Mn^2 Lq / a) = 0, the
  energy U as a parameter (e_j = energy density of segment j, model.md);
* free parameters (NBC + NINT - NDIM + 1 = 3): ICP = (M, T, U).  M is listed first so
  that AUTO's own fold detection (LP in the first continuation parameter) locates
  the maximum of M exactly; UZR = {M: 0} locates M = 0; UZSTOP = {T: pi} ends the run at
  T = pi (also exactly).  The continuation is the usual pseudo-arclength one in
  (u, M, T, U); T is the loading parameter.
* start: the exact planar solution at T = 0 (k1 = k0, k2 = k3 = 0, q = rotation about E1
  by the accumulated turning angle 2 pi sum xi k0).

Everything AUTO computes goes through bifpy's native `transpile=True` path (the callbacks
are traced with sympy into Fortran, compiled with gfortran and linked against AUTO-07p);
the exact Jacobians come from bifpy's AUTO_JACOBIAN (symbolic differentiation).
"""
from __future__ import annotations

import math
import os
import pathlib
import shutil
import subprocess
import tempfile
import time

import numpy as np

BUILD = pathlib.Path(__file__).resolve().parent / "build" / "auto"

I_T, I_U, I_M = 1, 2, 3          # 1-based AUTO parameter indices
#: Events: AUTO locates one special point per step, and a second event in the same step
#: is lost (seen here: the stop at T = pi + 0.05 swallowed M = 0 at T = pi).  At T = pi
#: these paths are unloaded (M = 0), so a user function T - pi would vanish together with
#: M there; U(pi) is therefore read at the located M = 0 point with |T - pi| < PI_MATCH,
#: and the run stops well past pi (T = pi + 0.7) so that the stop has a step of its own.
PI_MATCH = 1e-7
UZR = {I_M: 0.0}
UZSTOP = {I_T: math.pi + 0.7}
#: arclength weights of the parameters M and U (large on the 3-loop states), so that
#: the steps follow T and the solution
THL = {I_M: 0.01, I_U: 0.01}


def make_callbacks(model):
    """func, stpnt, bcnd, icnd of the quarter `model` (hexatlas QuarterModel)."""
    xi = [float(v) for v in model.xi]
    k0 = [float(v) for v in model.k0]
    a, b, Mn, loops = float(model.a), float(model.b), float(model.Mn), int(model.loops)
    m = len(xi)
    tp = 2.0 * math.pi
    U0 = 2.0 * Mn * Mn * sum(xi) / a

    def func(u, par):
        f = []
        for j in range(m):
            k1, k2, k3, q0, q1, q2, q3 = (u[7 * j + i] for i in range(7))
            x, kk = xi[j], k0[j]
            A = tp * a * (k1 - kk) + Mn
            c = math.pi * x
            f += [tp * (b - 1.0) * k2 * k3 * x / a,
                  (tp * k1 - A) * k3 * x / b,
                  (A - tp * b * k1) * k2 * x,
                  c * (-q1 * k1 - q2 * k2 - q3 * k3),
                  c * (q0 * k1 - q3 * k2 + q2 * k3),
                  c * (q3 * k1 + q0 * k2 - q1 * k3),
                  c * (-q2 * k1 + q1 * k2 + q0 * k3)]
        return f

    # the planar start: turning angle phi_j(s) = 2 pi (sum_{i<j} xi_i k0_i + xi_j k0_j s)
    phi0 = [tp * sum(xi[i] * k0[i] for i in range(j)) for j in range(m)]

    def stpnt(u, par, t):
        for j in range(m):
            ph = phi0[j] + tp * xi[j] * k0[j] * t
            u[7 * j + 0] = k0[j]
            u[7 * j + 1] = 0.0
            u[7 * j + 2] = 0.0
            u[7 * j + 3] = math.cos(0.5 * ph)
            u[7 * j + 4] = math.sin(0.5 * ph)
            u[7 * j + 5] = 0.0
            u[7 * j + 6] = 0.0
        par[I_T - 1] = 0.0
        par[I_U - 1] = loops * U0
        par[I_M - 1] = 0.0

    def bcnd(u0, u1, par):
        r = [u0[2], u0[4], u0[5], u0[3] * u0[3] + u0[6] * u0[6] - 1.0]
        for j in range(m - 1):
            o, p = 7 * j, 7 * (j + 1)
            r.append((u1[o] - k0[j]) - (u0[p] - k0[j + 1]))
            r += [u1[o + i] - u0[p + i] for i in range(1, 7)]
        T = par[I_T - 1]
        c, s = math.cos(0.5 * T) / math.sqrt(2.0), math.sin(0.5 * T) / math.sqrt(2.0)
        w, x, y, z = c, c, s, -s                                 # q_target(T)
        o = 7 * (m - 1)
        q0, q1, q2, q3 = u1[o + 3], u1[o + 4], u1[o + 5], u1[o + 6]
        r += [-x * q0 + w * q1 + z * q2 - y * q3,                # vector part of conj(qt) q
              -y * q0 - z * q1 + w * q2 + x * q3,
              -z * q0 + y * q1 - x * q2 + w * q3]
        r.append(par[I_M - 1] + 4.0 * math.pi * loops * u1[o + 2])
        return r

    def icnd(u, uold, udot, upold, par):
        E = 0.0
        for j in range(m):
            d = u[7 * j] - k0[j]
            k2, k3 = u[7 * j + 1], u[7 * j + 2]
            E = E + xi[j] * (tp * tp * (a * d * d + b * k2 * k2 + k3 * k3) + 2.0 * tp * Mn * d)
        return [par[I_U - 1] - loops * (2.0 * E + U0)]

    return func, stpnt, bcnd, icnd, 7 * m


def settings_for(model, ntst, ncol=4, eps=1e-10, epss=1e-10, dsmax=0.2, nmx=400):
    ndim = 7 * len(model.xi)
    return dict(ips=4, ndim=ndim, npar=3, nbc=ndim + 1, nint=1, nmx=nmx, npr=0,
                ntst=ntst, ncol=ncol, iad=3, ilp=1, isp=0, iads=1, itmx=9, itnw=7, nwtn=3,
                jac=1, ds=0.05, dsmin=1e-7, dsmax=dsmax, rl0=-1e6, rl1=1e6, a0=-1e9, a1=1e9,
                epsl=eps, epsu=eps, epss=epss)


class _Timer:
    """Times what bifpy's native path runs as subprocesses (gfortran, the executable)."""

    def __init__(self):
        self.calls = []

    def __enter__(self):
        from bifpy.auto import _process
        self._mod = _process.subprocess
        self._orig = self._mod.run
        timer = self

        def run(cmd, *args, **kw):
            t0 = time.perf_counter()
            out = timer._orig(cmd, *args, **kw)
            timer.calls.append((str(cmd[0]), time.perf_counter() - t0))
            return out

        self._mod.run = run
        return self

    def __exit__(self, *exc):
        self._mod.run = self._orig


def run_auto(model, ntst, ncol=4, keep=True, **kw):
    """One AUTO-07p continuation of `model` from T = 0 to pi (transpile=True).

    Returns (result, info) with info: total, exe (the AUTO executable's wall time),
    build (sympy tracing + gfortran compile + link, i.e. everything before the
    executable runs), dir (the kept output directory with model_exe and fort.2).
    """
    from bifpy import auto
    BUILD.mkdir(parents=True, exist_ok=True)
    func, stpnt, bcnd, icnd, ndim = make_callbacks(model)
    st = settings_for(model, ntst, ncol, **kw)
    old = tempfile.tempdir
    tempfile.tempdir = str(BUILD)
    try:
        with _Timer() as tm:
            t0 = time.perf_counter()
            res = auto.run(func, stpnt, st, icu=[I_M, I_T, I_U], bcnd=bcnd, icnd=icnd,
                           jac=auto.AUTO_JACOBIAN, bcnd_jac=auto.AUTO_JACOBIAN,
                           icnd_jac=auto.AUTO_JACOBIAN, uzr=UZR, uzstop=UZSTOP, thl=THL, transpile=True, keep_output=keep)
            total = time.perf_counter() - t0
    finally:
        tempfile.tempdir = old
    exe = sum(dt for c, dt in tm.calls if c.endswith("model_exe"))
    t_exe_start = None
    info = dict(total=total, exe=exe, build=total - exe - 0.0,
                dir=getattr(res, "output_directory", None))
    return res, info


def run_auto_checked(model, ntst, dsmax=(0.2, 0.05)):
    """run_auto, repeated with a smaller DSMAX while an event was lost (two special
    points in one step: AUTO then locates only one).  The times of all tries add up."""
    tries = []
    for d in dsmax:
        res, info = run_auto(model, ntst, dsmax=d)
        q = quantities(res, model)
        tries.append((d, info))
        if not q["missed"]:
            break
    info = dict(exe=sum(i["exe"] for _, i in tries), build=sum(i["build"] for _, i in tries),
                dir=tries[-1][1]["dir"], dsmax=[d for d, _ in tries],
                exe_last=tries[-1][1]["exe"])
    return res, q, info


def rerun_executable(outdir):
    """Time the already built native AUTO executable again in its own directory
    (same fort.2): the transpile=True path without re-tracing and re-compiling."""
    outdir = pathlib.Path(outdir)
    t0 = time.perf_counter()
    p = subprocess.run([str(outdir / "model_exe")], cwd=str(outdir), capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(p.stdout + p.stderr)
    return dt


def parse_branch(outdir):
    """Read fort.7 of a kept AUTO run: the branch's points (T, U, M, type)."""
    from bifpy.auto import _parsing
    return _parsing.parse_fort7(pathlib.Path(outdir) / "fort.7")


def branch_points(res):
    """[(T, U, M, type_name)] of every point AUTO reports along the (first) branch."""
    out = []
    for br in res.branches:
        for p in br.points:
            if p.all_parameters is not None:  # labeled points: full precision, PAR order
                T, U, M = p.all_parameters[:3]
            else:                             # fort.7 summary line, ICP order (M, T, U)
                M, T, U = p.parameters[:3]
            out.append((T, U, M, str(p.point_type).split(".")[-1]))
    return out


def quantities(res, model):
    """barrier, U(pi), T of M = 0, M max from AUTO's located special points.

    M max: the LP of the first continuation parameter (M) with the largest M that
    precedes an M = 0 point (UZ); barrier: U at the first UZ (M = 0) after that maximum
    minus U(0); U(pi): the end point at T = pi (UZSTOP)."""
    pts = branch_points(res)
    U0 = pts[0][1]
    # the connected path up to its first point at T = pi (AUTO runs on to pi + 0.05)
    iend = next((i for i, p in enumerate(pts) if "USER" in p[3] and abs(p[0] - math.pi) < PI_MATCH), None)
    if iend is not None:
        pts = pts[:iend + 1]
    # index order along the branch
    lps = [(i, p) for i, p in enumerate(pts) if "FOLD" in p[3] or "LIMIT" in p[3]]
    uzs = [(i, p) for i, p in enumerate(pts) if "USER" in p[3]]
    mx = None
    for i, p in lps:
        if p[2] <= 0:
            continue
        z = next(((j, q) for j, q in uzs if j > i and q[0] < math.pi - PI_MATCH), None)
        if z is not None and (mx is None or p[2] > mx[1][2]):
            mx = (i, p)
    if mx is None and lps:
        mx = max(lps, key=lambda ip: ip[1][2])
    zero = None
    if mx is not None:
        zero = next(((j, q) for j, q in uzs if j > mx[0] and q[0] < math.pi - PI_MATCH), None)
    # the point at T = pi: located by UZR on T, or by UZR on M when M = 0 there too
    last = pts[-1]
    reached = iend is not None
    ends = [last]
    # AUTO locates one special point per step: check that none was lost in between
    missed = mx is None or zero is None or not reached
    if not missed:
        seg = pts[:zero[0]]
        missed = (max(p[2] for p in seg) > mx[1][2] + 1e-9 * abs(mx[1][2])
                  or any(p[2] <= 0 for p in pts[mx[0]:zero[0]]))
    return dict(missed=missed, barrier=None if zero is None else zero[1][1] - U0,
                energy_pi=ends[0][1] if reached else None,
                theta_moment_zero=None if zero is None else zero[1][0],
                moment_max=None if mx is None else mx[1][2],
                steps=len(pts), reached_pi=reached, T_end=last[0])

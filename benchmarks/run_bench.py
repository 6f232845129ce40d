"""Work-precision benchmark: hexatlas against AUTO-07p (bifpy, native transpile=True path)
and scipy.integrate.solve_bvp on the fixed set of paths (common.PATHS).

    python benchmarks/run_bench.py            # writes benchmarks/results/

Errors are relative, against hexatlas's converged reference (common.hexatlas_reference,
n = 32 steps per unit edge, Newton 1e-12, events 1e-13), itself checked against AUTO at
NTST = 80.  Times are wall-clock seconds on this machine, in this one run:

* hexatlas: median of REPS runs after one warm-up, for `transition(...)` (the default:
  snaps followed, a-posteriori error estimate) and `transition(..., snaps=False,
  estimate_error=False)` ("hexatlas-bare").  compile_seconds: the JIT cost of the first
  call in a fresh process (numba, with its on-disk cache as installed).
* AUTO-07p: the native executable's wall time (bifpy transpile=True: sympy tracing +
  gfortran compile + link are compile_seconds).  Repetition 2 re-runs the same
  executable.
* scipy: one natural-parameter continuation per tolerance (scipy_model.run_scipy).

Every method is timed twice (repetition 1 and 2; AUTO's NTST 40/80 and scipy's finest
tolerance once, to stay within the time budget); summary.md reports the spread.  hexatlas's
repetition 2 runs after the other methods, so that its two repetitions sample different
stretches of the run, and a fixed pure-Python loop timed between the blocks (the speed
probe) shows how fast the host was in each.
"""
from __future__ import annotations

import csv
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from common import PATHS, QUANTITIES, hexatlas_quantities, hexatlas_reference, path_name, rel_err  # noqa: E402

RESULTS = HERE / "results"
if os.environ.get("BENCH_PATHS"):                      # e.g. BENCH_PATHS=5,6 for a quick look
    PATHS = [PATHS[int(i)] for i in os.environ["BENCH_PATHS"].split(",")]
    RESULTS = HERE / "build" / "results-partial"
QUICK = os.environ.get("BENCH_QUICK", "") not in ("", "0")
HEX_TOLS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
#: hexatlas runs per setting and repetition (the median is reported).  3 until the fourth
#: throughput round: a path takes 3-15 ms, shorter than this host's bursts of slowness, so a
#: median of 3 moved with them (two repetitions of one setting differed by 26 % in the
#: median, 82 % at most); 11 runs cost about 10 s per repetition
HEX_REPS = 11
AUTO_NTST = [5, 10, 20] if QUICK else [5, 10, 20, 40, 80]
AUTO_REP2_MAX_NTST = 10
SCIPY_TOLS = [1e-3, 1e-4, 1e-5] if QUICK else [1e-3, 1e-4, 1e-5, 1e-6]
SCIPY_REP2_MIN_TOL = 1e-5
FIELDS = ["method", "path", "setting", "seconds", "compile_seconds", "err_barrier",
          "err_energy_pi", "err_theta_moment_zero", "err_moment_max", "seconds_rep2", "note"]


def log(*a):
    print(f"[{time.strftime('%H:%M:%S')}]", *a, flush=True)


def errors(q, ref):
    return {f"err_{k}": rel_err(q.get(k), ref[k]) for k in QUANTITIES}


def jit_compile_seconds(cold=False):
    """First call minus second call of the same transition in a fresh process
    (cold: with an empty numba cache directory, i.e. compiling from scratch)."""
    code = ("import time, hexatlas\n"
            "t0 = time.perf_counter(); hexatlas.transition('star', 'corner', 1/3, tol=1e-6)\n"
            "t1 = time.perf_counter(); hexatlas.transition('star', 'corner', 1/3, tol=1e-6)\n"
            "t2 = time.perf_counter(); print((t1 - t0) - (t2 - t1))\n")
    env = dict(os.environ)
    if cold:
        import tempfile
        env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="numba-cold-", dir=HERE / "build")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=env)
    return float(out.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- hexatlas
def _time_hexatlas(p, tol, kw):
    """(median of HEX_REPS runs after one warm-up, the last Transition)."""
    import hexatlas
    t = hexatlas.transition(*p, tol=tol, **kw)          # warm-up
    ts = []
    for _ in range(HEX_REPS):
        t0 = time.perf_counter()
        t = hexatlas.transition(*p, tol=tol, **kw)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), t


def bench_hexatlas(refs, rows, compile_s):
    """Repetition 1 of every hexatlas setting (repetition 2: hexatlas_rep2, after the
    other methods, so that the two sample different stretches of the run)."""
    for p in PATHS:
        for bare in (False, True):
            kw = dict(snaps=False, estimate_error=False) if bare else {}
            for tol in HEX_TOLS:
                try:
                    sec, t = _time_hexatlas(p, tol, kw)
                    q = hexatlas_quantities(t)
                    note = f"n={t.n} {t.connected.status} final={t.final_state}"
                except Exception as exc:  # the engine fails at some tolerances: report it
                    sec, q, note = math.nan, {}, f"failed: {exc}"
                rows.append(dict(method="hexatlas-bare" if bare else "hexatlas", path=path_name(p),
                                 setting=f"tol={tol:g}", seconds=sec, compile_seconds=compile_s,
                                 seconds_rep2=math.nan, note=note, _case=(p, tol, kw), **errors(q, refs[p])))
        log("hexatlas", path_name(p), "done")


def hexatlas_rep2(rows):
    for r in rows:
        if not r["method"].startswith("hexatlas") or not math.isfinite(r["seconds"]):
            continue
        try:
            r["seconds_rep2"] = _time_hexatlas(*r["_case"])[0]
        except Exception:  # noqa: BLE001 - repetition 1 recorded the failure
            pass
    log("hexatlas repetition 2 done")


def speed_probe() -> float:
    """Seconds of a fixed pure-Python loop (about 0.3 s): the host's speed at this moment
    (this machine's varies by up to 1.5x from minute to minute)."""
    t0 = time.perf_counter()
    acc = 0.0
    for i in range(3_000_000):
        acc += i * 0.5
    return time.perf_counter() - t0


# ----------------------------------------------------------------------------- AUTO
def bench_auto(refs, rows, extra):
    import auto_model as am
    from hexatlas.engine.states import quarter_model
    for p in PATHS:
        model = quarter_model(*p)
        for ntst in AUTO_NTST:
            try:
                res, q, info = am.run_auto_checked(model, ntst)
                # repetition 2: the successful executable again (plus the failed tries' time)
                t2 = (am.rerun_executable(info["dir"]) + info["exe"] - info["exe_last"]
                      if ntst <= AUTO_REP2_MAX_NTST else math.nan)
                note = (f"steps={q['steps']} reached_pi={q['reached_pi']} dsmax={info['dsmax']}"
                        + (" EVENT MISSED" if q["missed"] else ""))
                sec, build = info["exe"], info["build"]
                extra.setdefault(path_name(p), {})[f"auto_ntst{ntst}"] = {k: q[k] for k in QUANTITIES}
            except Exception as exc:
                q, sec, build, t2, note = {}, math.nan, math.nan, math.nan, f"failed: {exc}"
            rows.append(dict(method="AUTO-07p", path=path_name(p), setting=f"NTST={ntst},NCOL=4",
                             seconds=sec, compile_seconds=build, seconds_rep2=t2, note=note,
                             **errors(q, refs[p])))
            log("AUTO", path_name(p), ntst, f"{sec:.2f}s", note)


# ----------------------------------------------------------------------------- scipy
def bench_scipy(refs, rows):
    import scipy_model as sm
    from hexatlas.engine.states import quarter_model
    for p in PATHS:
        model = quarter_model(*p)
        for tol in SCIPY_TOLS:
            t0 = time.perf_counter()
            q = sm.run_scipy(model, tol)
            sec = time.perf_counter() - t0
            t2 = math.nan
            if tol >= SCIPY_REP2_MIN_TOL and q["status"] == "reached_pi":
                t0 = time.perf_counter()
                sm.run_scipy(model, tol)
                t2 = time.perf_counter() - t0
            rows.append(dict(method="scipy", path=path_name(p), setting=f"tol={tol:g}",
                             seconds=sec, compile_seconds=0.0, seconds_rep2=t2,
                             note=f"{q['status']} solves={q['solves']}", **errors(q, refs[p])))
            log("scipy", path_name(p), tol, f"{sec:.2f}s", q["status"])


# ----------------------------------------------------------------------------- outputs
def cheapest(rows, method, path, thr, col="seconds"):
    """Cheapest setting of `method` on `path` whose barrier error is <= thr."""
    ok = [r for r in rows if r["method"] == method and r["path"] == path
          and r["err_barrier"] is not None and r["err_barrier"] <= thr
          and math.isfinite(r["seconds"])]
    if not ok:
        return None
    return min(ok, key=lambda r: r["seconds"])


def fmt_t(r):
    return "n/a" if r is None else f"{r['seconds']:.3g} s ({r['setting']})"


def write_outputs(rows, refs, extra, meta):
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / "work_precision.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in FIELDS})
    (RESULTS / "reference.json").write_text(json.dumps(
        {path_name(p): refs[p] for p in PATHS} | {"_auto": extra, "_meta": meta}, indent=1))
    plot(rows)
    lines = ["# Work-precision benchmark: hexatlas, AUTO-07p (bifpy), scipy solve_bvp", "",
             f"Run on {meta['date']}, {meta['cores']} cores, hexatlas at {meta['engine']}; `make bench` wall time: "
             f"see the end of this file. Errors: relative, against hexatlas's reference "
             f"(n = 32, Newton 1e-12, events 1e-13). Times: wall seconds, this run "
             f"(hexatlas: median of {HEX_REPS} after warm-up; AUTO: the native executable, "
             f"compile excluded; scipy: one continuation).", "",
             f"hexatlas JIT (first call in a fresh process, numba on-disk cache as installed): "
             f"{meta['jit']:.2f} s; with an empty cache (compiling from scratch): "
             f"{meta['jit_cold']:.1f} s. AUTO build (sympy tracing + gfortran + link, and bifpy's parsing) per run: "
             f"{meta['auto_build']:.2f} s (median).", "",
             "Host speed probe (a fixed pure-Python loop; lower is faster; times of two methods "
             "compare only as far as the probe around them agrees): "
             + ", ".join(f"{k} {v:.3f} s" for k, v in meta.get("speed_probe", [])) + ".", ""]
    methods = ["hexatlas", "hexatlas-bare", "AUTO-07p", "scipy"]
    for thr in (1e-6, 1e-8, 1e-9):
        lines += [f"## Time per path at barrier error <= {thr:g} (cheapest setting meeting it)", "",
                  "| path | hexatlas | hexatlas (snaps=False, no estimate) | AUTO-07p | scipy | "
                  "speed-up vs AUTO | speed-up vs scipy | speed-up (bare) vs AUTO |",
                  "|---|---|---|---|---|---|---|---|"]
        for p in PATHS:
            pn = path_name(p)
            c = {m: cheapest(rows, m, pn, thr) for m in methods}

            def su(a, b, col="seconds"):
                if c[a] is None or c[b] is None:
                    return "n/a"
                s1 = c[b][col] / c[a][col]
                s2 = c[b]["seconds_rep2"] / c[a]["seconds_rep2"] if c[a]["seconds_rep2"] and c[b]["seconds_rep2"] and math.isfinite(c[b]["seconds_rep2"]) and math.isfinite(c[a]["seconds_rep2"]) else math.nan
                return f"{s1:.0f}x" + ("" if not math.isfinite(s2) else f" (rep 2: {s2:.0f}x)")
            lines.append(f"| {pn} | {fmt_t(c['hexatlas'])} | {fmt_t(c['hexatlas-bare'])} | "
                         f"{fmt_t(c['AUTO-07p'])} | {fmt_t(c['scipy'])} | {su('hexatlas', 'AUTO-07p')} | "
                         f"{su('hexatlas', 'scipy')} | {su('hexatlas-bare', 'AUTO-07p')} |")
        lines.append("")
    # spread between repetitions
    lines += ["## Spread between the two repetitions", "",
              "| method | settings timed twice | median |t1 - t2| / mean | max |", "|---|---|---|---|"]
    for m in methods:
        sp = [abs(r["seconds"] - r["seconds_rep2"]) / (0.5 * (r["seconds"] + r["seconds_rep2"]))
              for r in rows if r["method"] == m and r["seconds_rep2"] is not None
              and math.isfinite(r["seconds_rep2"]) and math.isfinite(r["seconds"])]
        if sp:
            lines.append(f"| {m} | {len(sp)} | {statistics.median(sp):.1%} | {max(sp):.1%} |")
    lines.append("")
    # agreement hexatlas vs AUTO
    lines += ["## hexatlas against AUTO-07p at NTST = 80 (relative difference)", "",
              "| path | quantity | reference (hexatlas n=32) | AUTO NTST 80 | hexatlas tol 1e-11 | "
              "ref vs AUTO | hexatlas 1e-11 vs AUTO | within 1e-8 |", "|---|---|---|---|---|---|---|---|"]
    for p in PATHS:
        pn = path_name(p)
        a = extra.get(pn, {}).get(f"auto_ntst{max(AUTO_NTST)}", {})
        h = next((r for r in rows if r["method"] == "hexatlas" and r["path"] == pn
                  and r["setting"] == "tol=1e-11"), None)
        for k in QUANTITIES:
            av, rv = a.get(k), refs[p][k]
            hv = None
            if h is not None and h.get(f"err_{k}") is not None and rv is not None:
                hv = h.get("_val_" + k)
            d1 = rel_err(rv, av) if av is not None else None
            d2 = rel_err(hv, av) if (hv is not None and av is not None) else None
            ok = "n/a" if d2 is None else ("yes" if d2 <= 1e-8 else "**no**")
            f = lambda v: "n/a" if v is None else f"{v:.12g}"
            e = lambda v: "n/a" if v is None else f"{v:.1e}"
            lines.append(f"| {pn} | {k} | {f(rv)} | {f(av)} | {f(hv)} | {e(d1)} | {e(d2)} | {ok} |")
    lines += ["", "AUTO-07p writes its output (fort.7/fort.8) with 11 significant digits, so its "
              "values carry a rounding floor of about 1e-11 relative.", ""]
    # failures
    fails = [r for r in rows if "failed" in str(r["note"]) or (r["method"] == "scipy" and "reached_pi" not in str(r["note"]))]
    if fails:
        lines += ["## Failures", ""]
        for r in fails:
            lines.append(f"- {r['method']} {r['path']} {r['setting']}: {r['note']}")
        lines.append("")
    (RESULTS / "summary.md").write_text("\n".join(lines) + "\n")


def plot(rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colors = {"hexatlas": "C0", "hexatlas-bare": "C2", "AUTO-07p": "C3", "scipy": "C1"}
    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    for ax, k in zip(axes.flat, QUANTITIES):
        for m, col in colors.items():
            first = True
            for p in PATHS:
                pn = path_name(p)
                pts = sorted((r["seconds"], r[f"err_{k}"]) for r in rows
                             if r["method"] == m and r["path"] == pn and r[f"err_{k}"] is not None
                             and math.isfinite(r["seconds"]))
                if not pts:
                    continue
                x, y = zip(*pts)
                y = [max(v, 1e-16) for v in y]
                ax.loglog(x, y, "o-", color=col, ms=3, lw=0.8, alpha=0.8, label=m if first else None)
                first = False
        ax.set_title(f"relative error of {k}")
        ax.set_xlabel("wall time per path (s)")
        ax.set_ylabel("relative error")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Work-precision: 7 paths, one curve per path and method")
    fig.tight_layout()
    fig.savefig(RESULTS / "work_precision.png", dpi=110)


def main():
    t_start = time.perf_counter()
    meta = dict(date=time.strftime("%Y-%m-%d %H:%M"), cores=os.cpu_count())
    try:  # which engine was measured (others change it concurrently)
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True,
                             text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "../hexatlas"], cwd=HERE,
                               capture_output=True, text=True).stdout.strip()
        meta["engine"] = rev + (" + uncommitted changes in hexatlas/" if dirty else "")
    except OSError:
        meta["engine"] = "unknown"
    log("JIT compile time in a fresh process")
    (HERE / "build").mkdir(exist_ok=True)
    meta["jit"] = jit_compile_seconds()
    meta["jit_cold"] = jit_compile_seconds(cold=True)
    log("references")
    refs = {}
    for p in PATHS:
        _, refs[p] = hexatlas_reference(*p, n=32)
    rows, extra = [], {}
    probe = [("before hexatlas", speed_probe())]
    bench_hexatlas(refs, rows, meta["jit"])
    probe.append(("after hexatlas", speed_probe()))
    # keep the values of hexatlas tol 1e-11 for the agreement table
    import hexatlas
    for r in rows:
        if r["method"] == "hexatlas" and r["setting"] == "tol=1e-11":
            p = next(p for p in PATHS if path_name(p) == r["path"])
            try:
                q = hexatlas_quantities(hexatlas.transition(*p, tol=1e-11, snaps=False, estimate_error=False))
                for k in QUANTITIES:
                    r["_val_" + k] = q[k]
            except Exception:
                pass
    bench_auto(refs, rows, extra)
    probe.append(("after AUTO-07p", speed_probe()))
    builds = [r["compile_seconds"] for r in rows if r["method"] == "AUTO-07p" and math.isfinite(r["compile_seconds"])]
    meta["auto_build"] = statistics.median(builds) if builds else math.nan
    bench_scipy(refs, rows)
    probe.append(("after scipy", speed_probe()))
    hexatlas_rep2(rows)
    probe.append(("after hexatlas repetition 2", speed_probe()))
    meta["speed_probe"] = probe
    write_outputs(rows, refs, extra, meta)
    total = time.perf_counter() - t_start
    with open(RESULTS / "summary.md", "a") as f:
        f.write(f"\nrun_bench.py wall time: {total:.0f} s\n")
    log(f"done in {total:.0f} s")


if __name__ == "__main__":
    main()

"""hexatlas: transition atlas of curved-sided hexagram rings (Lu, Dai, Leanza, Hutchinson,
Zhao, JMPS 2023, Part II).

The package reads like the physics, in dependency order:

    section      cross-section constants a = EI1/GJ, b = EI2/GJ
    states       the ring and its quarter models
    rod          the 13 Kirchhoff rod equations and their exact Jacobian (compiled)
    bvp          the discretized multi-segment BVP (8th-order shooting)
    continuation pseudo-arclength continuation in the bending angle, events
    relax        constrained energy minimisation of the discrete rod at fixed T
    snaps        landing after a snap, release at T = pi
    shapes       positions and the whole ring by symmetry
    classify     naming the final configuration from its shape
    result       the result of a transition (Transition): summary, curves, shapes, to_dict
    transition   one transition: connected path, loading history, final state
    sweep        sweeps over kn, resumable, parallel        (tables: ranges)
    output       files of a run                              plots: figures
    cli          the `hexatlas` command

Quick start::

    import hexatlas
    t = hexatlas.transition("star", "corner", 1/3)
    t.final_state, t.barrier, t.path_frame()
"""
# hexatlas solves many small dense systems; a multithreaded BLAS only adds overhead (and,
# on a loaded machine, spin-waiting).  engine/blas.py keeps it to one thread unless the
# user said otherwise: through the environment, before numpy is imported (the CLI and its
# workers import hexatlas first), and, when numpy came first, for the duration of each
# transition.
from .engine import blas as _blas  # noqa: E402,F401  (first: before numpy)

from .engine.section import stiffness_ratios, torsion_factor  # noqa: E402
from .engine.states import Ring, quarter_model, STATES, LOADS  # noqa: E402

__all__ = ["Ring", "quarter_model", "transition", "Transition", "stiffness_ratios",
           "torsion_factor", "STATES", "LOADS"]
__version__ = "0.1.0"


def __getattr__(name):
    """`transition` and `Transition` are imported on first use: they load numba (~1 s),
    which the command line needs only when it computes (a bad option fails at once)."""
    if name in ("transition", "Transition"):
        from .engine import transition as _t
        return getattr(_t, name)
    raise AttributeError(f"module 'hexatlas' has no attribute {name!r}")


def engine_fingerprint() -> str:
    """Everything a computed result depends on besides its inputs: the hexatlas version,
    a hash of the engine's source files (the RK tableau included) and the versions of
    Python, numpy, scipy and numba.  Results cached on disk (sweep points, figure paths)
    are keyed by it, so a changed engine or library recomputes them."""
    import hashlib
    import platform
    from importlib.metadata import PackageNotFoundError, version
    from pathlib import Path
    h = hashlib.sha256(__version__.encode())
    here = Path(__file__).parent / "engine"
    for f in sorted(here.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    libs = [f"python={platform.python_version()}"]
    for lib in ("numpy", "scipy", "numba"):
        try:
            libs.append(f"{lib}={version(lib)}")
        except PackageNotFoundError:
            libs.append(f"{lib}=none")
    h.update(";".join(libs).encode())
    return f"{__version__}+{h.hexdigest()[:12]}"

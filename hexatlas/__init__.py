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
    transition   one transition: connected path, loading history, final state
    sweep        sweeps over kn, resumable, parallel        (tables: ranges)
    output       files of a run                              plots: figures
    cli          the `hexatlas` command

Quick start::

    import hexatlas
    t = hexatlas.transition("star", "corner", 1/3)
    t.final_state, t.barrier, t.path_frame()
"""
from .section import stiffness_ratios, torsion_factor
from .states import Ring, quarter_model, STATES, LOADS
from .transition import Transition, transition

__all__ = ["Ring", "quarter_model", "transition", "Transition", "stiffness_ratios",
           "torsion_factor", "STATES", "LOADS"]
__version__ = "0.1.0"

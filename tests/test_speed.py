"""The fast paths against the straightforward ones they replace: the compiled bordered
tangent and determinant sign, the compiled class determinants of the symmetry monitor, the
compiled lobe distance, the CSV writer without pandas (shapes to 12 digits), and the
sweep's chunking."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hexatlas.atlas.output import SHAPE_FLOAT_FORMAT, csv_text, shape_table, shape_text
from hexatlas.atlas.sweep import chunks
from hexatlas.engine.classify import polyline_distance
from hexatlas.engine.continuation import tangent_and_sign
from hexatlas.engine.monitor import SymmetryMonitor
from hexatlas.engine.transition import transition


def test_tangent_and_sign_equal_solve_and_numpy_det():
    rng = np.random.default_rng(0)
    for _ in range(500):
        n = int(rng.integers(2, 8))
        J, tp = rng.normal(size=(n - 1, n)), rng.normal(size=n)
        t, sign = tangent_and_sign(J, tp)
        assert abs(np.linalg.norm(t) - 1) < 1e-12 and t @ tp > 0
        assert np.abs(J @ t).max() < 1e-10
        assert sign == np.sign(np.linalg.det(np.vstack([J, t])))


def _segment_distance_numpy(A, B):
    """Closest approach of two polylines by dense sampling of every segment pair (a
    different method: converges to the exact distance from above)."""
    s = np.linspace(0, 1, 201)
    PA = (A[:-1, None] + s[None, :, None] * np.diff(A, axis=0)[:, None]).reshape(-1, 3)
    PB = (B[:-1, None] + s[None, :, None] * np.diff(B, axis=0)[:, None]).reshape(-1, 3)
    return np.sqrt(((PA[:, None] - PB[None]) ** 2).sum(-1)).min()


def test_polyline_distance_against_sampling():
    rng = np.random.default_rng(1)
    for _ in range(20):
        A = rng.normal(size=(int(rng.integers(2, 7)), 3))
        B = rng.normal(size=(int(rng.integers(2, 7)), 3)) + 0.5
        d, ref = polyline_distance(A, B), _segment_distance_numpy(A, B)
        assert d <= ref + 1e-12 and ref - d < 2e-2 * max(1.0, ref)
    # two parallel unit segments 0.3 apart
    assert polyline_distance(np.array([[0, 0, 0], [1, 0, 0.]]), np.array([[0, 0.3, 0], [1, 0.3, 0.]])) \
        == pytest.approx(0.3, abs=1e-15)


def test_pruned_group_distance_equals_every_pair():
    """The lobe gap's pruned search (pieces of CHUNK segments, bounding boxes) returns the
    minimum over every pair of polylines of the two groups, exactly."""
    from hexatlas.engine.classify import CHUNK, _groups_distance
    rng = np.random.default_rng(2)
    for _ in range(40):
        lines = []
        for _ in range(int(rng.integers(2, 7))):
            n = int(rng.choice([1, 2, CHUNK, CHUNK + 1, CHUNK + 2, int(rng.integers(3, 80))]))
            start = rng.normal(size=3) * 2
            lines.append(start + np.cumsum(rng.normal(size=(n, 3)) * 0.05, axis=0))
        na = int(rng.integers(1, len(lines)))
        Q = np.vstack(lines)
        off = np.cumsum([0] + [len(x) for x in lines])
        ref = min(polyline_distance(a, b) for a in lines[:na] for b in lines[na:])
        assert _groups_distance(Q, off, na) == ref


@pytest.mark.parametrize("path", [("star", "corner", 1 / 3), ("daisy", "corner", 2 / 3),
                                  ("line", "corner", 0.3), ("star", "corner+edge", 0.5)])
def test_compiled_class_determinants_equal_the_matrices(path):
    t = transition(*path, monitor=False)
    mon = SymmetryMonitor(t.problem)
    for P in t.connected.points:
        a, b = mon.determinants(P.x), mon.determinants_from_matrices(P.x)
        assert list(a) == list(b) == list(mon.classes)
        for k in a:
            assert a[k] == pytest.approx(b[k], abs=1e-11)


@pytest.mark.parametrize("path", [("star", "corner", 0.5), ("line", "corner+edge", 0.2),
                                  ("daisy", "edge", 0.9)])
def test_full_initials_are_the_initial_states(path):
    """The compiled left-end states of many solutions at once equal the reduced problem's
    initial_state (k and q) per solution, bit for bit, force and position zero."""
    problem = transition(*path, tol=1e-4, snaps=False, monitor=False).problem
    X = np.random.default_rng(3).normal(scale=3.0, size=(50, 4))
    Y = problem.full_initials(X)
    for x, y in zip(X, Y):
        y0, _ = problem.initial_state(x)
        assert np.array_equal(y[3:6], y0[:3]) and np.array_equal(y[9:13], y0[3:7])
        assert not y[0:3].any() and not y[6:9].any()


@pytest.mark.parametrize("path", [("star", "corner", 1 / 3), ("line", "corner", 0.3),
                                  ("eight", "edge", 1.0), ("daisy", "edge", 0.6)])
def test_shape_features_overlap_is_overlap_mask(path):
    """shape_features grids the loop in its SVD plane; overlap_mask in the plane of the
    eigenvectors of the covariance.  Any orthonormal basis of the plane gives the same
    mask, so the overlap fraction is the same."""
    from hexatlas.engine.classify import loop_overlap, overlap_mask, shape_features
    from hexatlas.engine.shapes import quarter_shape
    t = transition(*path, tol=1e-5, monitor=False)
    shp = quarter_shape(t.problem, t.final.x, 96)
    for thickness in (t.model.ring.thickness, 0.01, 0.05):
        mask, ds = overlap_mask(loop_overlap(shp, thickness)[0], thickness)
        feat = shape_features(shp, t.model.loops, thickness)
        assert feat.overlap == pytest.approx(ds[mask].sum() / ds.sum(), abs=1e-14)


def test_csv_text_is_pandas_text():
    t = transition("eight", "edge", 0.7)
    for which in ("history", "connected"):
        cols, rows = t.path_table(which)
        assert csv_text(cols, rows) == pd.DataFrame(rows, columns=cols).to_csv(index=False)
    cols, rows = shape_table(t, t.final)
    assert csv_text(cols, rows, SHAPE_FLOAT_FORMAT) == \
        pd.DataFrame(rows, columns=cols).to_csv(index=False, float_format=SHAPE_FLOAT_FORMAT)
    assert shape_text(t, t.final) == csv_text(cols, rows, SHAPE_FLOAT_FORMAT)


def _percent_rows(X, ints):
    return "".join(("%.12g," * X.shape[1] + "%d\n") % (*r, int(i)) for r, i in zip(X.tolist(), ints))


def test_compiled_format_is_the_percent_operator():
    """format_rows writes what "%.12g" writes: values at every scale (down to 1e-300; the
    tiny ones scaled in steps, those outside LOW..HIGH are Python's), random bit patterns
    (subnormal, huge, nan, inf), powers of ten and their neighbours, the carries
    9.9999999999995e k, exact ties at the 12th digit (half-even), signed zeros and
    negative integers."""
    from hexatlas.atlas.fastformat import HIGH, LOW, _rows_kernel, format_rows
    rng = np.random.default_rng(3)
    blocks = [rng.normal(size=(3000, 3)) * scale
              for scale in (1e-300, 1e-200, 1e-40, 1e-17, 1e-14, 1e-11, 1e-6, 1e-3, 0.2, 1.0, 30.0,
                            1e5, 1e11, 1e12, 1e15)]
    blocks.append(rng.integers(0, 2**63, size=30000, dtype=np.int64).view(np.float64).reshape(-1, 3))
    special = [-0.0, 0.0, np.inf, -np.inf, np.nan, 1e-11, 9.9999999999999e-12, 1234567890.125,
               1234567890.375, 123456789012.5, 123456789013.5, 1.00000000000005]
    for k in list(range(-40, 16)) + [-100, -200, -280, -290]:
        p = 10.0 ** k
        special += [p, np.nextafter(p, 0), np.nextafter(p, np.inf), 9.9999999999995 * p,
                    9.99999999999949 * p, 9.99999999999951 * p]
    for D in rng.integers(10**11, 10**12, 300):
        special += [(D + 0.5) / 10**q for q in range(12)]          # ties, exact or nearly
        special += [(D + 0.5) * 2.0**-60, (D + 0.5) * 1e-25]       # near ties, tiny
    special += [0.0] * (-len(special) % 3)
    blocks.append(np.array(special).reshape(-1, 3))
    for X in blocks:
        ints = rng.integers(-30, 30, len(X))
        assert format_rows(X, ints) == _percent_rows(X, ints)
        # and by the kernel itself: it leaves to Python only the values outside its range
        # (and the non-finite ones), and at most one in 10^4 of those inside
        holes = _rows_kernel(np.ascontiguousarray(X), ints.astype(np.int64))[1]
        ax = np.abs(X.ravel())
        outside = ~((ax >= LOW) & (ax < HIGH)) & (X.ravel() != 0)
        assert outside[holes].sum() == outside.sum()
        assert (~outside[holes]).sum() <= 1e-4 * X.size + 1
    assert format_rows(np.empty((0, 3)), np.empty(0, dtype=int)) == ""


def test_chunks_cover_every_task_once_in_order():
    todo = list(range(1003))
    for jobs in (1, 2, 7):
        pieces = chunks(todo, jobs)
        assert [x for p in pieces for x in p] == todo
        assert max(len(p) for p in pieces) <= 8
    assert chunks([1], 4) == [[1]]


_BLAS_PROBE = """
import numpy
from threadpoolctl import threadpool_info, threadpool_limits
threadpool_limits(2)                    # numpy's BLAS started before hexatlas, two threads
import hexatlas
from hexatlas.engine.blas import single_threaded
def threads():
    return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})
@single_threaded
def inside():
    return threads()
print(inside(), threads())
"""


@pytest.mark.parametrize("user_set", [False, True])
def test_blas_one_thread_during_a_call_when_numpy_came_first(user_set):
    """numpy imported before hexatlas (the environment variables come too late): the
    engine's calls still run on one BLAS thread and give the threads back; a user who set
    OPENBLAS_NUM_THREADS keeps them."""
    import os
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    if user_set:
        env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", _BLAS_PROBE], env=env, capture_output=True,
                         text=True, check=True).stdout.split("] [")
    inside, after = out[0] + "]", "[" + out[1].strip()
    assert after.endswith("2]")                     # numpy's threads, outside the call
    assert inside == ("[2]" if user_set else "[1]")

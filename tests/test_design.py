"""Design maps (kn x one ring parameter) as a user runs them: the [grid] spec, point names and
the table's parameter column, agreement with a sweep in kn alone at the same ring, the round
wire, refinement at each value of the parameter, the stability domain, the 2-D phase
diagrams, dask, and the sweep's throughput helpers."""
from __future__ import annotations

import pandas as pd
import pytest
from click.testing import CliRunner

from hexatlas.atlas.grid import stability_kn_values, stability_limits
from hexatlas.atlas.refine import refine_boundaries
from hexatlas.atlas.spec import SpecError, load_spec, parse_spec
from hexatlas.atlas.sweep import run_sweep
from hexatlas.cli import main
from hexatlas.engine.section import stiffness_ratios
from hexatlas.engine.states import Ring, quarter_model
from helpers import sweep_table, write_spec

GRID = """
name = "g"
tolerance = 1e-6
loads = ["edge"]
[grid]
parameter = "h_over_t"
values = [3.0, 4.0]
[states.star]
kn_min = 0.20
kn_max = 0.30
kn_step = 0.05
"""

ONE_D = """
name = "o"
tolerance = 1e-6
loads = ["edge"]
[states.star]
kn_min = 0.20
kn_max = 0.30
kn_step = 0.05
"""


_write = write_spec


_table = sweep_table


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("grid")
    r = CliRunner().invoke(main, ["sweep", str(_write(d, GRID)), "--out", str(d / "out"), "-j", "2", "-q"])
    assert r.exit_code == 0, r.output
    return d / "out"


def test_grid_spec_tasks_names_and_rings():
    spec = parse_spec(__import__("tomllib").loads(GRID))
    tasks = spec.tasks()
    assert len(tasks) == 2 * 3
    assert len({t.name for t in tasks}) == len(tasks)
    assert tasks[0].name == "star-edge-kn+0.2000-h_over_t3.0000"
    assert [t.ring.h_over_t for t in tasks] == [3.0] * 3 + [4.0] * 3
    # a sweep in kn alone keeps its names
    one = parse_spec(__import__("tomllib").loads(ONE_D))
    assert one.axis is None and one.tasks()[0].name == "star-edge-kn+0.2000"


def test_grid_range_form_and_the_design_spec():
    spec = load_spec("atlas_specs/design-h-over-t.toml")
    assert spec.axis.parameter == "h_over_t"
    assert spec.axis.values[0] == 2.0 and spec.axis.values[-1] == 8.0 and len(spec.axis.values) == 25
    assert len(spec.tasks()) == 25 * 752 and spec.point_files == "summary"


@pytest.mark.parametrize("grid, key", [
    ('parameter = "thickness_mm"\nvalues = [1.0]', "grid.parameter"),
    ('parameter = "h_over_t"\nvalues = [3.0]\nmin = 1.0', "grid.values"),
    ('parameter = "h_over_t"\nmin = 2.0\nmax = 3.0', "grid.step"),
    ('parameter = "h_over_t"\nvalues = [-1.0]', "grid.values"),
    ('parameter = "section"\nvalues = ["square"]', "grid.values[0]"),
    ('parameter = "section"\nmin = 1.0\nmax = 2.0\nstep = 1.0', "grid.values"),
    ('parameter = "poisson"\nmin = 0.1\nmax = 0.7\nstep = 0.1', "grid.max"),
])
def test_bad_grid_is_one_line_error_naming_the_key(tmp_path, grid, key):
    text = GRID.replace('parameter = "h_over_t"\nvalues = [3.0, 4.0]', grid)
    r = CliRunner().invoke(main, ["sweep", str(_write(tmp_path, text)), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert f": {key}:" in r.output and "Traceback" not in r.output


def test_stability_domain_spec_errors(tmp_path):
    text = ONE_D.replace("kn_min = 0.20\nkn_max = 0.30\n", 'domain = "stability"\nkn_min = 0.2\n')
    with pytest.raises(SpecError, match="states.star.kn_min: not allowed"):
        parse_spec(__import__("tomllib").loads(text))


def test_stability_domain_points_lie_inside_the_computed_range():
    ring = Ring(h_over_t=3.0)
    lo, hi = stability_limits("star", ring)
    kns = stability_kn_values("star", ring, 0.05)
    assert kns and all(lo < k < hi for k in kns)
    assert kns[0] - 0.05 <= lo and kns[-1] + 0.05 >= hi         # nothing inside left out
    assert all(abs(k / 0.05 - round(k / 0.05)) < 1e-9 for k in kns)
    text = ONE_D.replace("kn_min = 0.20\nkn_max = 0.30\nkn_step = 0.05", 'domain = "stability"\nkn_step = 0.05')
    spec = parse_spec(__import__("tomllib").loads(text + '[ring]\nh_over_t = 3.0\n'))
    assert [t.kn for t in spec.tasks()] == kns


def test_grid_table_column_and_agreement_with_a_sweep_in_kn_alone(grid_run, tmp_path):
    """The parameter column is named as the ring's key; at h/t = 4 the rows are the rows
    of the same sweep in kn alone on the paper's ring."""
    df = pd.read_csv(grid_run / "transitions.csv")
    assert list(df.columns[:4]) == ["state", "load", "kn", "h_over_t"]
    assert sorted(df.h_over_t.unique()) == [3.0, 4.0]
    run_sweep(load_spec(_write(tmp_path, ONE_D)), tmp_path / "one", jobs=1)
    at4 = df[df.h_over_t == 4.0].drop(columns=["h_over_t"])
    pd.testing.assert_frame_equal(_table(at4), _table(pd.read_csv(tmp_path / "one" / "transitions.csv")))
    # h/t changes the physics: the barrier at h/t = 3 differs
    b3 = df[df.h_over_t == 3.0].barrier.to_numpy()
    assert not (abs(b3 - at4.barrier.to_numpy()) < 1e-6).all()
    # point_files = "all" (the default) keeps the path files
    assert (grid_run / "points" / "star-edge-kn+0.2000-h_over_t3.0000" / "path.csv").exists()


def test_grid_tables_and_figures(grid_run):
    rg = pd.read_csv(grid_run / "ranges.csv")
    assert "h_over_t" in rg.columns and set(rg.h_over_t) == {3.0, 4.0}
    lim = pd.read_csv(grid_run / "stability_limits.csv")
    assert len(lim) == 2 and (lim.kn_lower < 0.2).all() and (lim.kn_upper > 0.7).all()
    for ext in ("png", "svg"):
        assert (grid_run / f"design_star_edge.{ext}").stat().st_size > 5_000


def test_refine_bisects_in_kn_at_each_value():
    """A synthetic outcome with a boundary that moves with h/t: kn* = 0.1 h/t - 0.15."""
    kn_star = lambda h: 0.1 * h - 0.15
    rows = []
    for h in (3.0, 4.0):
        for kn in (0.1, 0.2, 0.3):
            rows.append({"state": "star", "load": "edge", "kn": kn, "h_over_t": h,
                         "final_state": "a" if kn < kn_star(h) else "b", "edge_contact": None})
    seen = []

    def run(task):
        seen.append(task)
        return {"final_state": "a" if task.kn < kn_star(task.ring.h_over_t) else "b", "edge_contact": None}

    bd = refine_boundaries(pd.DataFrame(rows), Ring(), 1e-6, 1e-4, run=run, axis="h_over_t")
    assert list(bd.columns[:3]) == ["state", "load", "h_over_t"] and len(bd) == 2
    for _, b in bd.iterrows():
        assert b.kn_below < kn_star(b.h_over_t) <= b.kn_above and b.kn_above - b.kn_below <= 1e-4
    assert {t.ring.h_over_t for t in seen} == {3.0, 4.0} and all(t.axis == "h_over_t" for t in seen)


def test_round_wire_stiffness_and_section_grid(tmp_path):
    nu = 0.3
    assert stiffness_ratios(4.0, nu, "circle") == (1.3, 1.3)
    m = quarter_model("star", "corner", 1 / 3, Ring(section="circle", poisson=nu))
    assert m.a == m.b == 1.3
    assert Ring(section="circle").as_dict()["section"] == "circle"
    with pytest.raises(ValueError, match="section"):
        Ring(section="square")
    text = GRID.replace('parameter = "h_over_t"\nvalues = [3.0, 4.0]',
                        'parameter = "section"\nvalues = ["rectangle", "circle"]')
    spec = parse_spec(__import__("tomllib").loads(text))
    names = [t.name for t in spec.tasks()]
    assert names[-1] == "star-edge-kn+0.3000-sectioncircle"


def test_dask_local_cluster_grid_table_equals_local(grid_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = load_spec(_write(tmp_path, GRID))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp", host="127.0.0.1", dashboard_address=None) as cluster:
        run_sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address)
    got = pd.read_csv(tmp_path / "dask" / "transitions.csv")
    pd.testing.assert_frame_equal(_table(got), _table(pd.read_csv(grid_run / "transitions.csv")))


def test_refine_skips_unresolved_points():
    rows = [{"state": "star", "load": "edge", "kn": k, "final_state": f, "edge_contact": None,
             "status": "ok" if f != "unresolved" else "unresolved"}
            for k, f in ((0.1, "a"), (0.2, "unresolved"), (0.3, "b"))]

    def run(task):
        return {"final_state": "a" if task.kn < 0.22 else "b", "edge_contact": None, "status": "ok"}

    bd = refine_boundaries(pd.DataFrame(rows), Ring(), 1e-6, 1e-3, run=run)
    assert len(bd) == 1 and bd.outcome_below[0] == "a" and bd.outcome_above[0] == "b"
    assert bd.kn_below[0] < 0.22 <= bd.kn_above[0]


def test_refine_third_outcome_and_batched_probes():
    """A third outcome inside a bracket gives two boundaries, each within the resolution of
    the analytic one; computing each round's probes as one batch (run_many, as on the pool)
    gives the same table as probing through run."""
    def outcome(kn, h):
        return "a" if kn < 0.1 * h - 0.15 else ("c" if kn < 0.1 * h - 0.12 else "b")

    rows = [{"state": "star", "load": "edge", "kn": kn, "h_over_t": h, "final_state": outcome(kn, h),
             "edge_contact": None, "status": "ok"} for h in (3.0, 4.0) for kn in (0.1, 0.2, 0.3)]
    run = lambda task: {"final_state": outcome(task.kn, task.ring.h_over_t), "edge_contact": None,
                        "status": "ok"}
    batches = []

    def run_many(tasks):
        batches.append(len(tasks))
        return [run(t) for t in tasks]

    one = refine_boundaries(pd.DataFrame(rows), Ring(), 1e-6, 1e-4, run=run, axis="h_over_t")
    many = refine_boundaries(pd.DataFrame(rows), Ring(), 1e-6, 1e-4, axis="h_over_t", run_many=run_many)
    pd.testing.assert_frame_equal(one, many)
    assert len(one) == 4 and max(batches) >= 2
    for _, b in one.iterrows():
        exact = 0.1 * b.h_over_t - (0.15 if b.outcome_below == "a" else 0.12)
        assert b.kn_below < exact <= b.kn_above and b.kn_above - b.kn_below <= 1e-4


def test_design_limits_drawn_as_a_rerun_reads_them(grid_run, tmp_path):
    """The stability limits a fresh run computes are the numbers it writes (and a rerun
    reads back), so that the maps of a fresh run and of a rerun are the same bytes."""
    from hexatlas.atlas.grid import design_tables
    spec = parse_spec(__import__("tomllib").loads(GRID))
    df = pd.read_csv(grid_run / "transitions.csv")
    _, fresh = design_tables(spec, df, tmp_path, 1)              # computed: no file yet
    assert (tmp_path / "stability_limits.csv").exists()
    _, again = design_tables(spec, df, tmp_path, 1)              # read from the file
    pd.testing.assert_frame_equal(fresh.reset_index(drop=True), again.reset_index(drop=True),
                                  check_exact=True)

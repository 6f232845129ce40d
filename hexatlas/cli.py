"""The `hexatlas` command.  It holds no numerics: it checks arguments, calls the engine and
writes files."""
from __future__ import annotations

import logging
import math
import sys
from pathlib import Path

import click

from .states import LOADS, STATES

log = logging.getLogger("hexatlas")


def _positive(ctx, param, value):
    if value is None:
        return value
    if not (math.isfinite(value) and value > 0):
        raise click.BadParameter(f"{value!r} is not a positive number")
    return value


def _tol(ctx, param, value):
    if not (1e-14 <= value <= 1e-2):
        raise click.BadParameter(f"{value!r} is outside [1e-14, 1e-2]")
    return value


def _poisson(ctx, param, value):
    if not -1.0 < value < 0.5:
        raise click.BadParameter(f"{value!r} is outside (-1, 0.5)")
    return value


def ring_options(f):
    """Ring parameters shared by the commands."""
    for opt in reversed([
        click.option("--h-over-t", type=float, default=4.0, show_default=True, callback=_positive,
                     help="cross-section aspect ratio h/t"),
        click.option("--nu", type=float, default=1 / 3, show_default="1/3", callback=_poisson,
                     help="Poisson ratio"),
        click.option("--corner-radius-mm", type=float, default=1.0, show_default=True,
                     callback=_positive, help="corner radius r"),
        click.option("--edge-length-mm", type=float, default=200.0, show_default=True,
                     callback=_positive, help="edge length L"),
    ]):
        f = opt(f)
    return f


def _ring(h_over_t, nu, corner_radius_mm, edge_length_mm):
    from .states import Ring
    try:
        return Ring(h_over_t=h_over_t, poisson=nu, corner_radius_mm=corner_radius_mm,
                    edge_length_mm=edge_length_mm)
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="more log output on stderr")
@click.version_option(package_name="hexatlas")
def main(verbose):
    """Transition atlas of curved-sided hexagram rings (Kirchhoff rod continuation)."""
    logging.basicConfig(level=logging.WARNING - 10 * verbose, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")


@main.command()
@click.option("--state", type=click.Choice(STATES), required=True, help="initial state")
@click.option("--load", type=click.Choice(LOADS), required=True, help="loading positions")
@click.option("--kn", type=float, required=True, help="natural curvature L kappa_n / 2 pi (paper convention)")
@ring_options
@click.option("--tol", type=float, default=1e-8, show_default=True, callback=_tol,
              help="relative tolerance of the reported quantities")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="output directory [default: outputs/run/<state>-<load>-kn<X>/]")
@click.option("--no-plot", is_flag=True, help="skip path.png")
@click.option("-q", "--quiet", is_flag=True, help="print nothing")
def run(state, load, kn, h_over_t, nu, corner_radius_mm, edge_length_mm, tol, out, no_plot, quiet):
    """Compute one transition path: bend the ring from T = 0 to pi."""
    if not math.isfinite(kn):
        raise click.BadParameter(f"{kn!r} is not finite", param_hint="--kn")
    from .output import default_run_dir, write_run
    from .transition import transition
    ring = _ring(h_over_t, nu, corner_radius_mm, edge_length_mm)
    out = out or default_run_dir(state, load, kn)
    t = transition(state, load, kn, ring=ring, tol=tol)
    s = write_run(t, out, plot=not no_plot)
    if not quiet:
        click.echo(_human_summary(s, out))
    if s["status"] != "ok":
        sys.exit(1)


def _fmt_pi(x):
    return "-" if x is None else f"{x / math.pi:.4f} pi"


def _human_summary(s, out) -> str:
    lines = [f"{s['state']} hexagram, {s['load']} bend, kn = {s['kn']:.6g}"
             if s["state"] in ("star", "daisy") else f"{s['state']}, {s['load']} bend, kn = {s['kn']:.6g}"]
    fs = s["final_state"] + (" (edge contact)" if s.get("edge_contact") else "")
    lines.append(f"  final state      {fs}")
    if s["status"] != "ok":
        lines.append(f"  unresolved       {s['message']}")
    lines.append(f"  connected path   {s['path_end']}" + (f", folds at {', '.join(_fmt_pi(f) for f in s['folds'])}" if s["folds"] else ""))
    if s["snaps"]:
        lines.append(f"  snaps            {s['snaps']} at {', '.join(_fmt_pi(f) for f in s['snap_thetas'])}")
    if s["moment_max"] is not None:
        lines.append(f"  M max            {s['moment_max']:.6g} at T = {_fmt_pi(s['theta_moment_max'])}")
    lines.append(f"  M = 0 (saddle)   {_fmt_pi(s['theta_moment_zero'])}")
    b = s["barrier"]
    lines.append(f"  energy barrier   {'-' if b is None else f'{b:.8g}'}"
                 + ("" if s["error_estimate"] is None else f"  (+- {s['error_estimate']:.1e})"))
    ef = s["energy_final"]
    lines.append(f"  U(0), U(final)   {s['energy_initial']:.8g}, {'-' if ef is None else f'{ef:.8g}'}")
    lines.append(f"  time             {s['seconds'] * 1e3:.1f} ms, {s['steps']} steps, {s['newton_iterations']} Newton iterations")
    lines.append(f"  written to       {out}")
    return "\n".join(lines)




def _register_extensions():
    """Commands defined in their own modules (figures, scenes, animations)."""
    try:
        from .cli_figures import register
    except ImportError:
        return
    register(main)


_register_extensions()


if __name__ == "__main__":  # pragma: no cover
    main()

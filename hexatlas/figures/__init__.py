"""The drawing layer: run plots, the paper's figures and animations (matplotlib only here).

`savefig` is how every figure is written: byte-stable (no date or software stamp in the
metadata, a fixed SVG hash salt for the element ids), and atomic (a reader never sees a
half-written file); `savefigs` writes one figure in several formats at once."""
from __future__ import annotations

__all__ = ["savefig", "savefigs"]

#: the SVG hash salt: element ids depend only on the drawing
SVG_HASH_SALT = "hexatlas"
_NO_STAMP = {"svg": {"Date": None, "Creator": None}, "png": {"Software": None},
             "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None}}


def savefig(fig, path, **kw):
    """fig.savefig(path, **kw), byte-stable and atomic."""
    import io
    from pathlib import Path

    import matplotlib

    from ..atlas.files import atomic_write
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": SVG_HASH_SALT}):
        fig.savefig(buf, format=fmt, metadata=_NO_STAMP.get(fmt), **kw)
    atomic_write(path, buf.getvalue())


def savefigs(fig, paths, **kw):
    """savefig(fig, path, **kw) for each of `paths` (the same figure in several formats).

    Where multiprocessing forks by default (Linux), every file after the first is drawn in
    a forked copy of this process while this one draws the first: the paper atlas's phase
    map takes ~0.3 s as PNG and ~0.25 s as SVG, drawn one after the other at the end of the
    run.  A file whose process failed is drawn here again, so that its error is raised
    here; the files are the same bytes either way (tests/test_figures.py)."""
    import multiprocessing as mp
    import os
    import sys

    paths = list(paths)
    forked = []
    if len(paths) > 1 and hasattr(os, "fork") and mp.get_start_method(allow_none=False) == "fork":
        ctx = mp.get_context("fork")
        for stream in (sys.stdout, sys.stderr):    # a child must not repeat buffered output
            stream.flush()
        for path in paths[1:]:
            proc = ctx.Process(target=_savefig_quietly, args=(fig, path, kw), daemon=True)
            proc.start()
            forked.append((proc, path))
        paths = paths[:1]
    for path in paths:
        savefig(fig, path, **kw)
    for proc, path in forked:
        proc.join()
        if proc.exitcode != 0:
            savefig(fig, path, **kw)


def _savefig_quietly(fig, path, kw):
    """savefig in a forked process: exit status 1 on any failure, without a traceback
    (the parent draws the file again and reports the error)."""
    import sys
    try:
        savefig(fig, path, **kw)
    except BaseException:                     # noqa: BLE001 - reported by the parent
        sys.exit(1)

"""The console entry (`python -m hexatlas`, the `hexatlas` script) ends the process without
the interpreter's teardown: the exit status and every output must be what the ordinary
end gives."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hexatlas.cli.entry import exit_status

ROOT = Path(__file__).resolve().parents[1]

#: the same command, ended ordinarily: a profiler set makes `run` leave the end to the
#: interpreter (coverage and debuggers register their exit handlers before the command)
ORDINARY = ("import runpy, sys\n"
            "sys.setprofile(lambda *a: None)\n"
            "sys.argv = ['hexatlas'] + sys.argv[1:]\n"
            "runpy.run_module('hexatlas', run_name='__main__')\n")


def _both(args, tmp_path):
    out = []
    for how in ("quick", "ordinary"):
        a = [str(x).replace("{out}", str(tmp_path / how)) for x in args]
        cmd = [sys.executable, "-m", "hexatlas", *a] if how == "quick" else [sys.executable, "-c", ORDINARY, *a]
        out.append(subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600))
    return out


def test_exit_status_as_the_interpreter_derives_it():
    assert [exit_status(c) for c in (None, 0, 1, 2, 130, "a message")] == [0, 0, 1, 2, 130, 1]


def test_a_finished_run_ends_with_its_status_and_all_its_output(tmp_path):
    quick, ordinary = _both(["run", "--state", "star", "--load", "corner", "--kn", "0.3", "--no-plot",
                             "--out", "{out}"], tmp_path)
    assert quick.returncode == ordinary.returncode == 0, quick.stderr + ordinary.stderr
    # the report printed last reaches a pipe whole (the streams are flushed before the end);
    # its lines but the time taken are the same
    def report(r, how):
        return [line.replace(str(tmp_path / how), "D") for line in r.stdout.splitlines()
                if not line.strip().startswith("time ")]
    assert report(quick, "quick") == report(ordinary, "ordinary")
    assert report(quick, "quick")[-1].split() == ["written", "to", "D"]
    for name in ("path.csv", "connected_path.csv", "shape_final.csv"):   # result.json holds the time
        assert (tmp_path / "quick" / name).read_bytes() == (tmp_path / "ordinary" / name).read_bytes()
    s = json.loads((tmp_path / "quick" / "summary.json").read_text())
    assert s["status"] == "ok"


@pytest.mark.parametrize("args, status", [
    (["run", "--state", "star", "--load", "corner", "--kn", "nan"], 2),      # bad input
    (["no-such-command"], 2),
])
def test_failures_end_with_their_status_and_message(tmp_path, args, status):
    quick, ordinary = _both(args, tmp_path)
    assert quick.returncode == ordinary.returncode == status
    # the one line that says what is wrong (the usage line names the program as started)
    last = [r.stderr.strip().splitlines()[-1] for r in (quick, ordinary)]
    assert last[0] == last[1] and last[0].startswith("Error")

"""A hostile or mistyped ``--ray`` address: one line naming it and the forms that work, exit
code 2, no traceback, and the value not echoed at any length (Ray's own ValueError used to
come through as "error: Invalid address format: ..." without the fix)."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray")  # the `ray` extra; `make test` installs it

TASKGAMES = [str(Path(sys.executable).with_name("taskgames"))]


@pytest.mark.parametrize("address", ["bad addr", "host:notaport", ":::", "a" * 5000])
@pytest.mark.parametrize("command", [["play", "--store", "{store}"],
                                     ["collect", "--game", "pour-amount", "--trials", "1",
                                      "--store", "{store}"]])
def test_a_bad_ray_address_is_one_line_naming_the_fix(tmp_path, command, address):
    args = [a.replace("{store}", str(tmp_path / "s")) for a in command]
    r = subprocess.run([*TASKGAMES, *args, "--ray", address], capture_output=True, text=True,
                       timeout=120)
    lines = (r.stdout + r.stderr).strip().splitlines()
    assert r.returncode == 2, (r.returncode, lines[-5:])
    # Ray may log "Connecting to existing Ray cluster at ..." first; the error is one line.
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert errors == lines[-1:] and "Traceback" not in r.stderr, lines[-5:]
    assert errors[0].startswith("error: --ray ") and "auto" in errors[0] and "local" in errors[0]
    assert len(errors[0]) < 600

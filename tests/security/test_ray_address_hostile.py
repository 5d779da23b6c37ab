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


@pytest.mark.parametrize("address", ["bad addr", "host:notaport", "host:0", "host:65536",
                                     "host", "ray://", ":::", "host:6379\n", "h\x00st:6379",
                                     "x" * 301 + ":6379", "../etc:6379:1"])
def test_check_address_refuses_what_no_ray_version_can_use(address):
    from taskgames.record.ray_collect import check_address

    with pytest.raises(RuntimeError, match=r"^--ray .* is not a Ray address; pass auto"):
        check_address(address)


@pytest.mark.parametrize("address", ["auto", "local", "127.0.0.1:6379", "head-node.lab:6379",
                                     "[::1]:6379", "ray://head:10001", "ray://head"])
def test_check_address_passes_the_forms_that_work(address):
    from taskgames.record.ray_collect import check_address

    assert check_address(address) == address

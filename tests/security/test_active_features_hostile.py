"""``taskgames active-learn --features`` from a stranger: one line, exit 2, before any store is
read or anything is written (issue 16)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from taskgames.cli import app

runner = CliRunner()


@pytest.mark.parametrize("value", [
    "togo," * 5000 + "flow",                  # 25,000 characters
    "togo,togo,flow",                        # a feature twice
    "__import__('os').system('true')",       # code
    "togo,flow,empty;rm -rf /",              # shell
    "togo,\u00e9mpty",                        # not ASCII
    "togo,\x00flow",                          # a NUL byte
    ",,,",                                   # nothing
    "../../etc/passwd",                      # a path
])
def test_hostile_features_are_one_line(value, tmp_path):
    store = tmp_path / "episodes"
    store.mkdir()
    out = tmp_path / "o"
    r = runner.invoke(app, ["active-learn", "--store", str(store), "--out", str(out),
                            "--features", value])
    assert r.exit_code == 2, (r.output, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: --features "), r.stderr
    assert "Traceback" not in r.output + r.stderr
    assert len(lines[0]) < 400  # the value is named, not echoed whole
    assert not out.exists() and list(store.iterdir()) == []

"""`taskgames learn` from demo files, end to end through the real CLI."""

import numpy as np
from typer.testing import CliRunner

from taskgames.cli import app
from taskgames.learn import ExtGMM, ThGMM, load_model


def _write_demos(path, rng):
    rows = ["demo,t,x_x,x_y,liquid_height"]
    for d in range(3):
        t = np.linspace(0, 2, 40)
        x0 = rng.uniform(-1, 1, size=2)
        for ti in t:
            x = x0 * np.exp(-ti)
            rows.append(f"{d},{ti},{x[0]},{x[1]},{np.exp(-ti) + 0.1 * d}")
    path.write_text("\n".join(rows) + "\n")


def test_learn_ext_and_th(tmp_path):
    _write_demos(tmp_path / "d.csv", np.random.default_rng(0))
    runner = CliRunner()
    res = runner.invoke(app, ["learn", "--demos", str(tmp_path / "d.csv"), "--model", "ext",
                              "--features", "liquid_height", "-k", "2",
                              "--out", str(tmp_path / "m.npz")])
    assert res.exit_code == 0, res.output
    m = load_model(tmp_path / "m.npz")
    assert isinstance(m, ExtGMM) and m.feature_names_.tolist() == ["liquid_height"]
    res = runner.invoke(app, ["learn", "--demos", str(tmp_path / "d.csv"), "--model", "th",
                              "--features", "liquid_height", "--threshold", "0.5", "-k", "2",
                              "--out", str(tmp_path / "th.npz")])
    assert res.exit_code == 0, res.output
    assert isinstance(load_model(tmp_path / "th.npz"), ThGMM)
    res = runner.invoke(app, ["learn", "--demos", str(tmp_path / "d.csv"), "--model", "ext",
                              "--features", "viscosity", "--out", str(tmp_path / "x.npz")])
    assert res.exit_code == 2 and "lacks feature column(s) ['viscosity']" in res.output

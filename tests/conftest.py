"""Suite-wide set-up: offscreen GL for MuJoCo rendering, chosen before MuJoCo is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def kitchen_store(tmp_path_factory):
    """A real store recorded by `taskgames collect`: pour-no-spill trial 0 (seed 0) and
    pour-amount trials 0 and 1 (seed 0: mug at fill 1, bottle at fill 2). Read it, do not
    change it."""
    from typer.testing import CliRunner

    from taskgames.cli import app

    store = tmp_path_factory.mktemp("kitchen") / "episodes"
    for game, n in (("pour-no-spill", "1"), ("pour-amount", "2")):
        r = CliRunner().invoke(app, ["collect", "--game", game, "--trials", n, "--workers", "2",
                                     "--store", str(store)])
        assert r.exit_code == 0, r.output
    return store

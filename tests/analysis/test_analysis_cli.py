from typer.testing import CliRunner

from taskgames.cli import app


def test_report_command_clear_errors(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["report", "--store", str(tmp_path / "none"),
                              "--out", str(tmp_path / "r.html")])
    assert res.exit_code == 2
    assert "is not a directory" in res.output
    empty = tmp_path / "empty"
    empty.mkdir()
    res = runner.invoke(app, ["report", "--store", str(empty), "--out", str(tmp_path / "r.html")])
    assert res.exit_code == 2 and "no complete episodes" in res.output
    res = runner.invoke(app, ["report", "--store", str(empty), "--section", "nofile"])
    assert res.exit_code != 0 and "TITLE=FILE.html" in res.output
    assert not (tmp_path / "r.html").exists()

"""What README.md and docs/episodes.md say, checked against the program and a real store
(conftest.py: episodes recorded by `taskgames collect`)."""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from taskgames.cli import app
from taskgames.record.collect import KITCHEN_TOLERANCES
from taskgames.record.tolerances import DEFAULT_TOLERANCES

ROOT = Path(__file__).resolve().parents[1]
EPISODES_MD = (ROOT / "docs" / "episodes.md").read_text(encoding="utf-8")
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _flat(text: str) -> str:
    return " ".join(text.split())


def _sql_examples() -> list[str]:
    block = re.search(r"```sql\n(.*?)```", EPISODES_MD, re.S).group(1)
    return [q.strip() for q in block.split(";") if q.strip()]


@pytest.mark.parametrize("query", _sql_examples())
def test_every_sql_example_returns_rows(kitchen_store, query):
    r = CliRunner().invoke(app, ["sql", query, "--store", str(kitchen_store), "--json"])
    assert r.exit_code == 0, r.output
    rows = [json.loads(line) for line in r.output.splitlines()]
    assert rows, query
    assert all(v is not None for row in rows for v in row.values()), rows


def test_the_object_names_of_the_examples_are_the_kitchen_s(kitchen_store):
    r = CliRunner().invoke(app, ["sql", "SELECT DISTINCT obj FROM world", "--store",
                                 str(kitchen_store), "--json"])
    names = {json.loads(line)["obj"] for line in r.output.splitlines()}
    assert {"hand", "mug", "bottle", "pancake_maker", "table", "particle_000"} <= names
    assert not {"maker", "mix_000"} & names
    for old in ("'maker'", "mix_000", "'mix_"):
        assert old not in EPISODES_MD


def _tolerance_table() -> dict[str, tuple[str, str]]:
    rows = re.findall(r"^\| `(\w+)` \| ([^|]+) \| ([^|]+) \|$", EPISODES_MD, re.M)
    return {k: (d, kt) for k, d, kt in rows if k in DEFAULT_TOLERANCES}


def _number(cell: str) -> float:
    return float(re.match(r"\s*([0-9.e+-]+)", cell).group(1))


def test_the_tolerance_table_is_the_code_and_every_meta_json(kitchen_store):
    table = _tolerance_table()
    assert set(table) == set(KITCHEN_TOLERANCES)
    for key, (default, kitchen) in table.items():
        assert _number(default) == DEFAULT_TOLERANCES[key], key
        assert _number(kitchen) == KITCHEN_TOLERANCES[key], key
    metas = [json.loads(p.read_text()) for p in kitchen_store.glob("*/meta.json")]
    assert len(metas) == 3
    for m in metas:
        assert {k: m["tolerances"][k] for k in KITCHEN_TOLERANCES} == KITCHEN_TOLERANCES


def test_the_quaternion_degrees_are_the_bound_of_the_tolerance():
    # Four components each within tol: ‖Δq‖ ≤ 2 tol, a rotation of at most 4 asin(tol).
    for tol, text in ((1e-3, "at most 0.23°"), (1e-2, "at most 2.3°")):
        assert f"{math.degrees(4 * math.asin(tol)):.2g}°" in text
        assert text in _flat(EPISODES_MD)
    assert "at most 2.3°" in _flat(README)
    for wrong in ("≈ 0.6°", "≈ 1.1°)", "≈ 0.11°"):
        assert wrong not in README + EPISODES_MD


def test_collected_ids_are_the_hash_the_docs_describe(kitchen_store):
    assert "a hash of game, session seed, trial and player" in _flat(EPISODES_MD)
    for p in kitchen_store.glob("*/meta.json"):
        m = json.loads(p.read_text())
        h = hashlib.sha1(f"{m['game']}|{m['session_seed']}|{m['trial']}|{m['player']}"
                         .encode()).hexdigest()[:8]
        assert m["episode_id"] == f"{m['game']}-s{m['session_seed']}-t{m['trial']:03d}-{h}"


def test_the_readme_command_table_has_every_command():
    table = "\n".join(line for line in README.splitlines() if line.startswith("| `taskgames "))
    cli = typer.main.get_command(app)
    missing = []
    for name, cmd in cli.commands.items():
        subs = list(getattr(cmd, "commands", {})) or [None]
        for sub in subs:
            pattern = (rf"`taskgames {re.escape(name)}[ `]" if sub is None else
                       rf"`taskgames {re.escape(name)} [^`]*\b{re.escape(sub)}\b")
            if not re.search(pattern, table):
                missing.append(f"{name} {sub or ''}".strip())
    assert missing == []

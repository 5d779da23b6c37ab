import re

import pyarrow as pa
import pytest

from taskgames.analysis.pipeline import store_metas, store_players, store_provenance
from taskgames.record.episode import write_episode
from taskgames.record.meta import now_iso
from taskgames.record.schema import CONTACT_SCHEMA, INPUT_SCHEMA, SCHEMA_VERSION, WORLD_SCHEMA


def _table(schema, n, make_row):
    rows = {name: [] for name in schema.names}
    for i in range(n):
        for k, v in make_row(i).items():
            rows[k].append(v)
    return pa.Table.from_pydict(rows, schema=schema)


def _episode(store, eid, player, seed):
    meta = {
        "schema_version": SCHEMA_VERSION, "episode_id": eid, "game": "pour-no-spill",
        "condition": {"viscosity": 3}, "trial": 0, "player": player, "seed": seed,
        "versions": {"taskgames": "0.1.0"}, "model_xml": "<mujoco/>", "timestep": 0.001,
        "tolerances": {"pos": 1e-4}, "objects": {"mug": {"type": "container"}},
        "t_begin": 0.0, "t_end": 0.1, "status": "complete",
        "score": {"spilled": 0, "on_maker": 5}, "created": now_iso(),
    }
    world = _table(WORLD_SCHEMA, 2, lambda i: {"time": 0.1 * i, "obj": "mug",
                                               **{c: 0.0 for c in WORLD_SCHEMA.names[2:]}})
    contacts = _table(CONTACT_SCHEMA, 0, dict)
    inputs = _table(INPUT_SCHEMA, 2, lambda i: {c: 0.1 * i for c in INPUT_SCHEMA.names})
    write_episode(store / eid, meta, world, contacts, inputs)


def test_players_and_provenance_from_store(tmp_path):
    _episode(tmp_path, "ep-a", "scripted", 1)
    _episode(tmp_path, "ep-b", "web:anon7", 5)
    (tmp_path / "half-written").mkdir()  # no meta.json: skipped
    (tmp_path / ".tmp" / "x").mkdir(parents=True)  # the store's scratch space: skipped
    (tmp_path / "damaged").mkdir()
    (tmp_path / "damaged" / "meta.json").write_text("{not json")  # logged and skipped
    metas = store_metas(tmp_path)
    assert sorted(metas) == ["ep-a", "ep-b"]
    assert store_players(metas) == {"ep-a": "scripted", "ep-b": "web:anon7"}
    text = store_provenance(tmp_path, metas)
    assert "episodes: 2 complete (pour-no-spill: 2)" in text
    assert "seeds: 1..5" in text and "web:anon7 ×1" in text


def test_missing_store_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="is not a directory"):
        store_metas(tmp_path / "nope")


def test_report_from_a_store_end_to_end(tmp_path):
    """Real store, real timelines, real SWI-Prolog query, through the CLI."""
    from typer.testing import CliRunner

    from taskgames.cli import app
    from taskgames.timeline.synthetic import scripted_pour

    store = tmp_path / "episodes"
    for k, (v, tilt) in enumerate([(1, 40.0), (4, 55.0), (8, 70.0)]):
        ep = scripted_pour(episode_id=f"ns-{k}", trial=k, seed=k, tilt_deg=tilt,
                           n_spill=2 if v < 8 else 0, rate=50.0,
                           condition={"viscosity": v, "container": "mug", "fill_level": None})
        write_episode(store / f"ns-{k}", ep.meta, ep.world, ep.contacts, ep.inputs)
    out = tmp_path / "report.html"
    res = CliRunner().invoke(app, ["report", "--store", str(store), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert str(out.resolve()) in res.output
    text = out.read_text()
    assert re.search(r"3 episodes \(3 pour-no-spill,\s+0 pour-amount\), 3 trajectory segments",
                     text)
    assert "simulator_value_tt(data(mug, D), I, TL)" in text
    assert "holds_tt(on(mug, table), [_, B], TL)" in text
    # the scripted pours keep hand contact through the carry: the paper's query is used
    assert re.search(r"in contact with the hand \(the paper&#x27;s III-D query.*?Used; hand "
                     r"contact covers", text, re.S)
    assert "Fig. 5 - mug trajectories while in contact with the hand" not in text  # in the PNG
    assert "trajectories of the mug while in contact with the hand" in text
    assert "holds_tt(tilted_x(mug, pi/6)" in text
    assert text.count("data:image/png;base64,") == 5
    # the scripted tilt grows with the level: the angle finding holds on these 3 episodes
    assert re.search(r"Tilt angle increases with viscosity.*?<b>(holds|not significant)</b>",
                     text, re.S)


def test_fragmented_hand_contact_falls_back_to_the_carry(tmp_path):
    from taskgames.analysis.pipeline import report_from_store
    from taskgames.timeline.synthetic import scripted_pour

    store = tmp_path / "episodes"
    for k in range(2):
        ep = scripted_pour(episode_id=f"ns-{k}", trial=k, seed=k, rate=50.0)
        rows = ep.contacts.to_pylist()
        for r in rows:  # the hand lets go of the contact 0.3 s after the grasp
            if {r["o1"], r["o2"]} == {"hand", "mug"} and r["num"] == 0:
                r["time"] = 1.3
        rows.sort(key=lambda r: r["time"])
        contacts = pa.Table.from_pylist(rows, schema=ep.contacts.schema)
        write_episode(store / f"ns-{k}", ep.meta, ep.world, contacts, ep.inputs)
    from taskgames.kb import KnowledgeBase

    kb = KnowledgeBase.from_store(store, timelines=True)
    text = report_from_store(store, tmp_path / "r.html", kb=kb).read_text()
    assert "the mug from leaving the table until it rests on it again. Used: hand contact " \
           "covers 0.0 s" in text
    assert "trajectories of the mug while carried (off the table)" in text
    assert re.search(r"2 episodes \(2 pour-no-spill,\s+0 pour-amount\), 2 trajectory", text)
    ep = scripted_pour(episode_id="ns-late", rate=50.0)
    write_episode(store / "ns-late", ep.meta, ep.world, ep.contacts, ep.inputs)
    with pytest.raises(ValueError, match=r"does not match the store: 1 of the store's episodes"):
        report_from_store(store, tmp_path / "r2.html", kb=kb)

"""Red team: a store written by someone else. Its meta.json values become Prolog atoms in the
facts file the worker loads (a clause file: a directive slipped into it would run), so every
hostile text must arrive as data, exactly, and nothing may run or be written."""

from __future__ import annotations

import json

import pytest

from taskgames.kb import KnowledgeBase, QueryError
from taskgames.kb.facts import atom
from taskgames.record.episode import write_episode
from taskgames.timeline.synthetic import scripted_pour

EVIL = [
    "x').\n:- initialization(shell('touch {m}')).\n%",
    "a'b\\\\c\"d",
    "nul\x00and\x01ctrl\x1f\x7f",
    "end. :- shell('touch {m}'). x",
    "ünïcødé ✓ \u2028 line sep",
    "0'x",
    "[]",
]


@pytest.fixture()
def hostile_store(tmp_path):
    marker = tmp_path / "pwned"
    root = tmp_path / "store"
    ep = scripted_pour(episode_id="ep-evil")
    meta = dict(ep.meta)
    values = [v.format(m=marker) for v in EVIL]
    meta["condition"] = {f"k{i}": v for i, v in enumerate(values)} | {"viscosity": 2}
    meta["player"] = values[0]
    meta["game"] = values[3]
    write_episode(root / "ep-evil", meta, ep.world, ep.contacts, ep.inputs)
    return root, marker, values


def test_hostile_meta_values_are_data(hostile_store):
    root, marker, values = hostile_store
    with KnowledgeBase.from_store(root) as kb:
        a = kb.query("timeline_info(TL, G, C)")
    assert not marker.exists()
    assert a[0]["TL"] == "ep-evil" and a[0]["G"] == values[3]
    got = a[0]["C"]
    for i, v in enumerate(values):
        assert got[f"k{i}"] == v, (i, got[f"k{i}"], v)


def test_hostile_meta_from_the_facts_cache_too(hostile_store):
    root, marker, values = hostile_store
    KnowledgeBase.from_store(root).close()  # writes and compiles the cache
    with KnowledgeBase.from_store(root) as kb:  # loads the .qlf
        assert kb.query("timeline_info(TL, G, _)") == [{"TL": "ep-evil", "G": values[3]}]
    assert not marker.exists()


def test_forged_index_stamp_with_garbage_is_not_served(hostile_store):
    root, marker, _ = hostile_store
    KnowledgeBase.from_store(root).close()
    d = root / "ep-evil"
    info = json.loads((d / "timeline.json").read_text())
    (d / "bodies.parquet").write_bytes(b"not parquet at all")
    (d / "timeline.json").write_text(json.dumps(info))  # stamp still right, data broken
    (root / ".taskgames").rename(root / ".old-cache")  # no cached facts to hide behind
    with KnowledgeBase.from_store(root) as kb:  # the damaged index is rebuilt
        assert kb.query("timeline(TL)") == [{"TL": "ep-evil"}]
        assert kb.query("simulator_value(position(mug, P), 1.0, 'ep-evil')")
    assert not marker.exists()


def test_a_store_full_of_garbage_names_each_and_answers_the_rest(tmp_path):
    root = tmp_path / "store"
    ep = scripted_pour(episode_id="ep-ok")
    write_episode(root / "ep-ok", ep.meta, ep.world, ep.contacts, ep.inputs)
    (root / "ep-list").mkdir()
    (root / "ep-list" / "meta.json").write_text("[1, 2, 3]")
    (root / "ep-huge").mkdir()
    (root / "ep-huge" / "meta.json").write_text('{"episode_id": "ep-huge", "a": ' * 50 + "1"
                                                 + "}" * 50)
    (root / "../../escape").resolve()  # names are folder names only: nothing to traverse
    with KnowledgeBase.from_store(root) as kb:
        assert kb.query("timeline(TL)") == [{"TL": "ep-ok"}]
        assert {n for n, _ in kb.skipped} >= {"ep-list", "ep-huge"}


def test_rules_cannot_reach_the_facts_loader(hostile_store):
    root, marker, _ = hostile_store
    with KnowledgeBase.from_store(root) as kb:
        for goal in ("tg_kb:tg_load_facts('/etc/passwd')", "load_files('/etc/passwd', [])",
                     "qcompile('/tmp/x')", "unload_file('/tmp/x')"):
            with pytest.raises(QueryError) as e:
                kb.query(goal)
            assert e.value.kind == "sandbox"
    assert not marker.exists()


def test_control_characters_made_by_a_query_arrive_as_text(hostile_store):
    root, _, _ = hostile_store
    with KnowledgeBase.from_store(root) as kb:
        a = kb.query("atom_codes(A, [120, 10, 0, 34, 92, 13, 31, 127]), atom_length(A, N)")
    assert a == [{"A": "x\n\x00\"\\\r\x1f\x7f", "N": 8}]


def _renamed(table, columns, names: dict):
    import pyarrow as pa

    for col in columns:
        values = [names.get(v, v) for v in table.column(col).to_pylist()]
        i = table.schema.get_field_index(col)
        table = table.set_column(i, col, pa.array(values, pa.string()).dictionary_encode())
    return table


def test_hostile_particle_names_in_the_particles_block_of_the_facts(tmp_path):
    # The particles' in/2 facts are written together at the end of the facts file (issue 13),
    # keyed by the particle's name from a store someone else wrote: those names must arrive
    # as data too, each found again by its name, and nothing may run.
    marker = tmp_path / "pwned"
    ep = scripted_pour(episode_id="ep-names")
    olds = [k for k, v in ep.meta["objects"].items() if v.get("type") == "particle"]
    names = {old: (EVIL[i % len(EVIL)].format(m=marker) + f"#{i}") for i, old in enumerate(olds)}
    objects = {names.get(k, k): v for k, v in ep.meta["objects"].items()}
    for v in objects.values():
        if v.get("type") == "liquid":
            v["members"] = [names.get(m, m) for m in v["members"]]
    meta = dict(ep.meta, objects=objects)
    world = _renamed(ep.world, ["obj"], names)
    contacts = _renamed(ep.contacts, ["o1", "o2"], names)
    write_episode(tmp_path / "store" / "ep-names", meta, world, contacts, ep.inputs)
    with KnowledgeBase.from_store(tmp_path / "store") as kb:
        got = {a["X"] for a in kb.query("holds_tt(in(X, mug), I, TL)")}
        assert got == set(names.values()) | {"mix"}  # the liquid as a whole is in it too
        assert {a["X"] for a in kb.query("partOf(X, mix)")} == set(names.values())
        for name in list(names.values())[:4]:  # one particle's intervals, by its name
            want = [a for a in kb.query("holds_tt(in(X, C), I, TL)") if a["X"] == name]
            assert kb.query(f"holds_tt(in(X, C), I, TL), X == {atom(name)}") == want and want
    assert not marker.exists()

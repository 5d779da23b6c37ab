"""A knowledge base loaded from the saved timeline indexes answers exactly as one built from
the full timelines (particle values read from Parquet on demand)."""

import pytest

from taskgames.kb import PAPER_QUERIES, POUR_RULE, KnowledgeBase
from taskgames.record.episode import write_episode
from taskgames.timeline.synthetic import scripted_pour


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("store")
    for i, visc in enumerate((2, 6)):
        ep = scripted_pour(episode_id=f"ep-{i}", trial=i, n_spill=2 * i,
                           condition={"viscosity": visc, "container": "mug", "fill_level": None})
        write_episode(root / f"ep-{i}", ep.meta, ep.world, ep.contacts, ep.inputs)
    return root


@pytest.mark.parametrize("goal", [
    *PAPER_QUERIES.values(),
    "hasType(P, particle), simulator_value_tt(data(P, D), [2.0, 3.5], 'ep-1')",
    "simulator_value(position(particle_003, P), 4.2, TL)",
    "simulator_value_tt(bbox(particle_010, B), I, 'ep-0')",
])
def test_same_answers(store, goal):
    with KnowledgeBase.from_store(store, rules=[POUR_RULE]) as idx, \
            KnowledgeBase.from_store(store, rules=[POUR_RULE], timelines=True) as full:
        assert not idx.timelines and len(idx) == 2 and len(full.timelines) == 2
        a = idx.query(goal, timeout=30)
        assert a == full.query(goal, timeout=30)
        assert a  # each goal has answers, so the comparison means something


def test_where_filters_before_loading(store):
    with KnowledgeBase.from_store(store, where={"viscosity": "6"}) as kb:
        assert kb.ids == ["ep-1"]


@pytest.mark.parametrize("fn", ["position", "orientation", "lin_vel", "ang_vel", "bbox", "data"])
def test_rows_sent_by_reference_equal_rows_sent_as_text(store, fn):
    # copy_term/2 makes a list that is not the rows' own term: it goes back as text.
    from taskgames.timeline.index import index_store

    with KnowledgeBase(index_store(store)) as kb:
        assert kb._refs()
        ref = kb.query(f"simulator_value_tt({fn}(mug, V), I, TL)")
        text = kb.query(f"simulator_value_tt({fn}(mug, V0), I, TL), copy_term(V0, V)")
    assert ref and [(a["I"], a["TL"], a["V"]) for a in ref] == \
        [(a["I"], a["TL"], a["V"]) for a in text]
    assert len(ref[0]["V"]) > 10


def test_a_forged_reference_is_left_alone(store):
    with KnowledgeBase.from_store(store) as kb:
        a = kb.query("X = ['$tg_rows'=[position, 'ep-0', mug, 1, 999999]]")
    assert a == [{"X": {"$tg_rows": ["position", "ep-0", "mug", 1, 999999]}}]

"""The particles' in/2 facts are written particle by particle (issue 13: the pour rule walks one
particle's intervals over every timeline, and that walk was a cache miss per clause past
1,000 episodes), while answers still come timeline by timeline."""

import pytest

from taskgames.kb import POUR_RULE, KnowledgeBase
from taskgames.kb.facts import write_facts
from taskgames.timeline import Timeline
from taskgames.timeline.index import index_from_timeline
from tests.kb.conftest import episodes, write_pours


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return write_pours(tmp_path_factory.mktemp("store"), n=3)


def test_each_particles_in_facts_are_one_run_of_lines_across_timelines(tmp_path):
    tls = [Timeline.from_episode(ep) for ep in episodes()]
    path = tmp_path / "facts.pl"
    with open(path, "w", encoding="utf-8") as fh:
        n = write_facts(fh, [index_from_timeline(tl, {}) for tl in tls], tls[0].config.eps)
    lines = path.read_text(encoding="utf-8").splitlines()
    assert n == sum(1 for x in lines if x.endswith(".") and not x.startswith(("%", ":-")))
    ins = [(i, x.split(",")[1]) for i, x in enumerate(lines) if x.startswith("fl2(in,particle")]
    runs = {}
    for i, p in ins:
        runs.setdefault(p, []).append(i)
    assert len(runs) > 10
    for rows in runs.values():  # consecutive lines, and from more than one timeline
        assert rows == list(range(rows[0], rows[0] + len(rows)))
    timelines = {x.split(",")[3] for x in lines if x.startswith("fl2(in,particle_000,")}
    assert len(timelines) == len(tls)
    # Every interval of every timeline is there once.
    want = sum(iv.begins.size for tl in tls for k, iv in tl.fluents.items()
               if k[0] == "in" and k[1].startswith("particle"))
    assert len(ins) == want


@pytest.mark.parametrize("goal", ["holds_tt(in(X, C), I, TL)", "holds_tt(in(X, mug), I, TL)",
                                  "holds_tt(in(X, pancake_maker), I, TL)"])
def test_in_answers_over_every_timeline_come_timeline_by_timeline(store, goal):
    with KnowledgeBase.from_store(store, isolated=False) as kb:
        every = kb.query(goal)
        tls = [t["TL"] for t in kb.query("timeline(TL)")]
        each = [dict(s, TL=t) for t in tls for s in kb.query(goal.replace("TL)", f"'{t}')"))]
        assert len(tls) == 3 and every
        assert [a["TL"] for a in every] == [a["TL"] for a in each]
        assert sorted(map(str, every)) == sorted(map(str, each))


def test_one_particle_over_every_timeline_is_each_timeline_in_order(store):
    with KnowledgeBase.from_store(store, rules=[POUR_RULE], isolated=False) as kb:
        every = kb.query("holds_tt(in(particle_003, C), I, TL)")
        each = [dict(s, TL=t["TL"]) for t in kb.query("timeline(TL)")
                for s in kb.query(f"holds_tt(in(particle_003, C), I, '{t['TL']}')")]
        assert every == each and len({a["TL"] for a in every}) == 3
        pours = kb.query("occurs(pour(M, P))")
        assert {(a["M"], a["P"]) for a in pours} >= {("mug", "pancake_maker")}

"""A tiny active-learning run end to end (issue 16): real episodes played from the store's plan,
real Prolog selection, real mixtures, real robot pours in MuJoCo."""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor

import pytest

from taskgames.experiments.active import collecting, loop, result
from taskgames.experiments.active.scoring import score_situations, situation_key
from taskgames.experiments.game_demos import fit_game_models
from taskgames.experiments.game_features import ACTIVE_FEATURES
from taskgames.record.plan import Plan
from taskgames.record.studydb import PlanError


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """Three mug demonstrations of the game's target 20, played from a plan."""
    path = tmp_path_factory.mktemp("al") / "episodes"
    conds = [{"container": "mug", "fill_level": lv, "viscosity": 4} for lv in (1, 2, 3)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        eids = collecting.collect_conditions(path, conds, source="manual", seed=7, pool=pool)
    assert len(eids) == 3 and len(set(eids)) == 3
    return path


def test_the_plan_is_played_and_marked_done(base):
    with Plan(base) as plan:
        items = plan.items()
    assert [it.state for it in items] == ["done"] * 3
    assert all(it.source == "manual" and it.episode_id for it in items)
    cache = collecting.DemoCache()
    demos = cache.update(base)
    assert cache.n_episodes == 3 and len(demos) == 3
    assert sorted(d.fill_level for d in demos) == [1, 2, 3]
    assert all(d.target == 20 and d.poured[-1] > 10 for d in demos)
    # Seen episodes are not selected again.
    assert cache.update(base) == demos


def test_asked_items_never_take_a_plain_collects_ids(base, tmp_path):
    """Item i is played as trial 40 + i; a plain ``collect`` of 41 trials with the same seed
    stores trial 40 under ``episode_id(game, seed, 40, player)``. That episode is already in the
    store here: the asked item must be stored beside it, not mistaken for it."""
    from taskgames.record.episode import read_episode
    from taskgames.record.plan_collect import plan_episode_id
    from taskgames.record.store import EpisodeStore
    from taskgames.record.trial import episode_id

    store = tmp_path / "s"
    EpisodeStore.create(store)
    src = read_episode(next(p for p in base.iterdir() if p.is_dir()))
    plain = episode_id(collecting.GAME, 7, collecting.PLAYER_TRIAL_OFFSET, "scripted")
    EpisodeStore.open(store).add({**src.meta, "episode_id": plain}, src.world, src.contacts,
                                 src.inputs)
    eids = collecting.collect_conditions(store, [{"container": "mug", "fill_level": 2}],
                                         source="active-learning", seed=7)
    with Plan(store) as plan:
        (item,) = plan.items()
    assert eids == [item.episode_id] == [plan_episode_id(item, "scripted", 7)]
    assert sorted(EpisodeStore.open(store).ids()) == sorted([plain, eids[0]])
    meta = read_episode(store / eids[0]).meta
    assert meta["plan_item"] == item.id and meta["condition"]["fill_level"] == 2


def test_a_refused_condition_queues_nothing(tmp_path):
    store = tmp_path / "s"
    with pytest.raises(PlanError, match="cannot be played"):
        collecting.collect_conditions(store, [{"container": "mug", "fill_level": 2},
                                              {"container": "mug", "fill_level": 1,
                                               "target": 30}], source="active-learning", seed=0)
    with Plan(store) as plan:
        assert plan.items() == []


def test_tiny_loop_active_and_uniform(base, tmp_path):
    out = tmp_path / "al"
    res = loop.run_active_learning(base, out=out, rounds=1, budget=1, seeds=(3,),
                                   targets=(10, 20), containers=("mug",), fill_levels=(2,),
                                   n_components=6, workers=2, max_duration=6.0)
    assert res.keys == [("mug", 2, 10), ("mug", 2, 20)]
    assert [(r.strategy, r.round, r.episodes) for r in res.rounds] == [
        ("active", 0, 0), ("active", 1, 1), ("uniform", 0, 0), ("uniform", 1, 1)]
    by = {(r.strategy, r.round): r for r in res.rounds}
    r0 = by["active", 0]
    assert len(r0.pours) == 2 and by["uniform", 0].pours == r0.pours  # a shared round 0
    # The active round asked for the weakest situation after round 0 (the same fit: seed 3).
    models0 = res_models(base)
    weakest = score_situations(models0, res.keys, r0.errors())[0]
    active1 = by["active", 1]
    assert [situation_key(c) for c in active1.asked] == [weakest.key]
    # What each strategy asked for went into its own store's plan and was played.
    for strategy, source in loop.SOURCES.items():
        with Plan(out / "stores" / f"{strategy}-s3") as plan:
            items = plan.items()
        assert [(it.source, it.state) for it in items] == [(source, "done")]
    # Every pour is kept on disk (a rerun pours only what is missing).
    cached = [json.loads(f.read_text()) for f in (out / "pours").glob("*.json")]
    assert len(cached) >= 4
    made = {(tuple(c["situation"]), c["poured"]) for c in cached}
    assert {(p.key, p.poured) for r in res.rounds for p in r.pours} == made
    again = loop.evaluate(res_models(base), res.keys, seed=3, max_duration=6.0,
                          cache_dir=out / "pours")
    assert again == r0.pours
    data = json.loads((out / "active.json").read_text())
    assert len(data["results"]) == 4 and data["results"][1]["asked"] == active1.asked
    paths = result.write_outputs(res, out)
    table = json.loads(paths["json"].read_text())
    assert [r["episodes"] for r in table["rounds"]] == [0, 1]
    assert table["summary"]["uniform_final"] == by["uniform", 1].accuracy
    assert paths["plot"].stat().st_size > 5000
    assert "| episodes | active mean |" in paths["md"].read_text()
    title, html = result.report_section(res)
    assert "active" in title and "<img" in html


def res_models(base):
    return fit_game_models(collecting.DemoCache().update(base), n_components=6, seed=3,
                           features=ACTIVE_FEATURES)  # the loop's


def test_bad_settings_are_refused(base, tmp_path):
    with pytest.raises(ValueError, match="budget of at least one episode a round"):
        loop.run_active_learning(base, out=tmp_path, rounds=3, budget=2)
    with pytest.raises(ValueError, match="seeds must be distinct"):
        loop.run_active_learning(base, out=tmp_path, seeds=(1, 1))
    with pytest.raises(ValueError, match="unknown strategies"):
        loop.run_active_learning(base, out=tmp_path, strategies=("greedy",))
    with pytest.raises(ValueError, match="no playable condition"):
        loop.run_active_learning(base, out=tmp_path, targets=(50,), fill_levels=(1, 2))


def test_episodes_to_reach():
    import numpy as np

    eps = np.array([0, 4, 8, 12])
    assert result.episodes_to_reach(eps, np.array([0.5, 0.7, 0.9, 0.9]), 0.9) == 8
    assert result.episodes_to_reach(eps, np.array([0.5, 0.7, 0.8, 0.85]), 0.9) is None


def test_demo_round_asks_plays_and_pours_again(base, tmp_path):
    """The short version in `make demo`: one round after the robot experiment."""
    from taskgames.experiments.active.demo_round import run_demo_round
    from taskgames.experiments.pour_amount_robot import run_pour_amount_robot

    robot = run_pour_amount_robot(base, targets=(20,), containers=("mug",), fill_levels=(2,),
                                  n_components=6, workers=2, max_duration=6.0)
    dest = tmp_path / "active" / "episodes"
    rnd = run_demo_round(dest, robot, k=1, n_components=6, workers=2)
    assert len(rnd.asked) == 1 and len(rnd.episodes) == 1
    assert rnd.scores[0].condition == {k: rnd.asked[0][k] for k in ("container", "fill_level",
                                                                    "target")}
    # The one situation it measured (mug, 2, 20) is scored by its error; the others by novelty.
    tried = [s for s in rnd.scores if s.tried]
    assert [s.key for s in tried] == [("mug", 2, 20)]
    assert all(s.key[0] == "mug" for s in rnd.scores) and len(rnd.scores) == 18
    assert [p.key for p in rnd.after] == [rnd.scores[0].key]
    assert set(rnd.before) == {rnd.scores[0].key}
    with Plan(dest) as plan:
        assert [(it.source, it.state) for it in plan.items()] == [("active-learning", "done")]
    title, html = rnd.report_section()
    assert "one active round" in title and "rejected" in html and "<table" in html
    # fresh=True starts the round's store anew (k=0: nothing asked, nothing played).
    again = run_demo_round(dest, robot, k=0, n_components=6, workers=2, fresh=True)
    with Plan(dest) as plan:
        assert plan.items() == []
    assert again.asked == [] and again.episodes == [] and again.after == []


def test_table_merges_curves_by_episodes():
    """The baseline evaluated after its last round only: its row is the 8-episode one."""
    keys = [("mug", 2, 20), ("mug", 2, 10)]

    def rr(strategy, seed, rnd, eps, poured):
        pours = [loop.Pour(k, p, 0, "tilted back") for k, p in zip(keys, poured, strict=True)]
        return loop.RoundResult(strategy, seed, rnd, eps, pours)

    rounds = []
    for seed in (0, 1):
        rounds += [rr("active", seed, 0, 0, (20, 20)), rr("uniform", seed, 0, 0, (20, 20)),
                   rr("active", seed, 1, 4, (20, 10)), rr("active", seed, 2, 8, (20, 10)),
                   rr("uniform", seed, 2, 8, (20, 10 + 4 * seed))]
    res = loop.ActiveLearningResult(rounds=rounds, budget=8, n_rounds=2, seeds=(0, 1), keys=keys)
    rows = result.table_rows(res)
    assert [r["episodes"] for r in rows] == [0, 4, 8]
    assert rows[0]["active mean"] == rows[0]["uniform mean"] == 0.5
    assert rows[1]["active mean"] == 1.0 and rows[1]["uniform mean"] == ""
    assert rows[2]["uniform mean"] == 0.75 and rows[2]["uniform per seed"] == "0: 1.000, 1: 0.500"
    s = result.summary(res)
    assert s["uniform_final"] == 0.75 and s["active_episodes_to_reach_uniform_final"] == 4
    assert s["fraction_of_uniform_episodes"] == 0.5
    assert s["per_seed"] == {"0": {"uniform_final": 1.0, "active_episodes": 4.0},
                             "1": {"uniform_final": 0.5, "active_episodes": 0.0}}
    assert len(result.per_target_rows(res)) == 4


def test_partial_runs_are_left_out_of_the_curves(tmp_path):
    """A run still going (or cut short) has only round 0: the curves use complete runs."""
    keys = [("mug", 2, 20)]
    p = [loop.Pour(keys[0], 20, 0, "tilted back")]
    miss = [loop.Pour(keys[0], 26, 0, "time limit")]
    rounds = [loop.RoundResult("active", 0, 0, 0, miss), loop.RoundResult("active", 0, 1, 4, p),
              loop.RoundResult("uniform", 0, 0, 0, miss), loop.RoundResult("uniform", 0, 1, 4, p),
              loop.RoundResult("active", 1, 0, 0, miss), loop.RoundResult("uniform", 1, 0, 0, miss)]
    res = loop.ActiveLearningResult(rounds=rounds, budget=4, n_rounds=1, seeds=(0, 1), keys=keys)
    eps, acc, seeds = result.curves(res, "active")
    assert seeds == (0,) and acc.tolist() == [[0.0, 1.0]] and eps.tolist() == [0, 4]
    assert result.summary(res)["compared_seeds"] == [0]
    # What a run writes reads back the same.
    path = tmp_path / "active.json"
    path.write_text(json.dumps(res.to_json()))
    back = result.load_result(path)
    assert [(r.strategy, r.seed, r.round, r.pours) for r in back.rounds] == \
        [(r.strategy, r.seed, r.round, r.pours) for r in rounds]
    path.write_text("{")
    with pytest.raises(ValueError, match="not an active.json"):
        result.load_result(path)


def test_summary_says_when_neither_strategy_improved():
    keys = [("mug", 2, 20), ("mug", 2, 10)]
    hit = [loop.Pour(k, k[2], 0, "tilted back") for k in keys]
    half = [hit[0], loop.Pour(keys[1], 16, 0, "time limit")]
    rounds = [loop.RoundResult("active", 0, 0, 0, hit), loop.RoundResult("active", 0, 1, 4, half),
              loop.RoundResult("uniform", 0, 0, 0, hit), loop.RoundResult("uniform", 0, 1, 4, half)]
    res = loop.ActiveLearningResult(rounds=rounds, budget=4, n_rounds=1, seeds=(0,), keys=keys)
    assert result.summary(res)["active_episodes_to_reach_uniform_final"] == 0
    text = result.summary_text(res)
    assert "neither strategy improved" in text and "Uniform: 50.0% after 4." in text

"""The loop's link to the game database: conditions into the store's plan, the simulated player
plays what the plan holds, and the new episodes become demonstrations.

:class:`DemoCache` keeps the demonstration of every episode it has seen, so a round selects the
pouring segments (the same Prolog query as ``learn-from-games``, :data:`SEGMENT_QUERY`) of its
new episodes only, not of the whole store again.
"""

from __future__ import annotations

import logging
from pathlib import Path

from taskgames.experiments.game_demos import SEGMENT_QUERY, GameDemo, demo_from_timeline
from taskgames.games import PourAmount

log = logging.getLogger(__name__)

GAME = PourAmount.name


class DemoCache:
    """Demonstrations by episode id (None: the episode had no pouring segment)."""

    def __init__(self) -> None:
        self.demos: dict[str, GameDemo | None] = {}

    @property
    def n_episodes(self) -> int:
        """Episodes read so far, with or without a pouring segment."""
        return len(self.demos)

    def update(self, store) -> list[GameDemo]:
        """Read the store's pour-amount episodes not seen yet; returns all demonstrations, in
        episode id order.
        """
        from taskgames.kb import KnowledgeBase
        from taskgames.record.episode import read_episode
        from taskgames.record.errors import EpisodeError
        from taskgames.record.scan import iter_metas
        from taskgames.timeline.store import store_root

        root = store_root(store)
        episodes = []
        for d, meta in iter_metas(root, where={"game": GAME}):
            eid = str(meta.get("episode_id", d.name))
            if eid in self.demos:
                continue
            try:
                episodes.append(read_episode(d))
            except EpisodeError as exc:  # damaged: skipped and named, not fatal
                log.warning("episode %s is damaged and left out: %s", d.name, exc)
                self.demos[eid] = None
        if episodes:
            longest: dict[str, tuple[str, tuple[float, float]]] = {}
            with KnowledgeBase.from_episodes(episodes) as kb:
                for a in kb.query(SEGMENT_QUERY, timeout=60.0):
                    iv = (float(a["I"][0]), float(a["I"][1]))
                    old = longest.get(a["TL"])
                    if old is None or iv[1] - iv[0] > old[1][1] - old[1][0]:
                        longest[a["TL"]] = (str(a["C"]), iv)
                for eid, tl in kb.timelines.items():
                    if eid in longest:
                        self.demos[eid] = demo_from_timeline(tl, *longest[eid])
                    else:
                        log.info("episode %s has no pouring segment; not a demonstration", eid)
                        self.demos[eid] = None
        return [self.demos[k] for k in sorted(self.demos) if self.demos[k] is not None]


PLAYER_TRIAL_OFFSET = 40
"""Trial index of plan item 0 for the simulated player. The scripted player learns over a
session (``learn_tau`` = 12 trials); the robot's requests are played by players who have
already played the demo's 40 trials, not by beginners (``collect --from-plan`` plays item i as
trial i, a beginner's first trials). The trial index is only the player's experience: the
episode's id is the plan item's (``record.plan_collect.plan_episode_id``), so it never collides
with the ids of a plain ``collect`` into the same store (whose trial 40 + i would be this
item's). Otherwise this is ``record.plan_collect``'s play: one leased claim per item, the item
marked done with its episode, which names the item."""


def _play_item(args) -> str:
    """Play one planned condition and store it (in a worker); returns the episode id."""
    from taskgames.games import Trial
    from taskgames.record.collect import KITCHEN_TOLERANCES
    from taskgames.record.errors import EpisodeExistsError
    from taskgames.record.plan_collect import plan_episode_id
    from taskgames.record.runner import record_trial
    from taskgames.record.store import EpisodeStore

    game, item, source, player, seed, store = args
    ep = record_trial(game, Trial(index=PLAYER_TRIAL_OFFSET + item.id,
                                  condition=dict(item.condition)),
                      player=player, session_seed=seed, tolerances=KITCHEN_TOLERANCES)
    # As ``collect --from-plan`` writes them: the episode names the plan item it played.
    meta = {**ep.meta, "episode_id": plan_episode_id(item, player, seed),
            "plan_item": item.id, "plan_source": source}
    try:
        return EpisodeStore.open(store).add(meta, ep.world, ep.contacts, ep.inputs)
    except EpisodeExistsError:  # a resumed run: the same item was stored before
        return str(meta["episode_id"])


def collect_conditions(store, conditions: list[dict], *, source: str, seed: int,
                       player: str = "scripted", pool=None) -> list[str]:
    """Queue ``conditions`` in the store's plan (``source``) and let the simulated player play
    every pending item of that source; returns the ids of the episodes played.

    The plan checks each condition with the game and queues nothing when one is refused
    (:class:`~taskgames.record.studydb.PlanError`). An item whose play fails is released
    (pending again) before the error is raised.
    """
    from taskgames.record.plan import Plan
    from taskgames.record.store import EpisodeStore

    root = Path(store)
    if not root.exists():
        EpisodeStore.create(root)
    with Plan(root) as plan:
        if conditions:
            plan.add(GAME, list(conditions), source=source)
        items = []
        while (item := plan.claim(game=GAME, source=source)) is not None:
            items.append(item)
        game = PourAmount()  # the items were claimed with game=GAME: one Game for them all
        jobs = [(game, it, source, player, seed, str(root)) for it in items]
        played: dict[int, str] = {}
        try:
            results = map(_play_item, jobs) if pool is None else pool.map(_play_item, jobs)
            for it, eid in zip(items, results, strict=True):
                plan.complete(it.id, eid)
                played[it.id] = eid
        finally:
            for it in items:
                if it.id not in played:
                    plan.release(it.id)
    return list(played.values())

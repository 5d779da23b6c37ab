"""Episodes from a real EpisodeStore, filtered like `--where`."""

from taskgames.record.store import EpisodeStore
from taskgames.timeline.stats import stats_table
from taskgames.timeline.store import iter_store, matches
from taskgames.timeline.synthetic import scripted_pour


def test_matches_meta_and_condition_keys_as_text():
    meta = {"game": "pour-no-spill", "trial": 3, "condition": {"viscosity": 2}}
    assert matches(meta, {"game": "pour-no-spill", "viscosity": "2", "trial": "3"})
    assert not matches(meta, {"viscosity": "3"})
    assert not matches(meta, {"colour": "red"})


def test_store_object_and_folder_give_the_same_episodes(tmp_path):
    store = EpisodeStore.create(tmp_path / "s")
    for i, visc in enumerate((2, 4)):
        ep = scripted_pour(episode_id="", trial=i,
                           condition={"viscosity": visc, "container": "mug", "fill_level": None})
        store.add(ep.meta, ep.world, ep.contacts, ep.inputs)
    by_obj = [e.meta["trial"] for e in iter_store(store, {"viscosity": 4})]
    by_dir = [e.meta["trial"] for e in iter_store(tmp_path / "s", {"viscosity": "4"})]
    assert by_obj == by_dir == [1]
    t = stats_table(tmp_path / "s")
    assert t.num_rows == 2 and sorted(t.column("viscosity").to_pylist()) == [2, 4]


def test_iter_store_skips_and_notes_damaged_episodes(tmp_path):
    import pytest

    from taskgames.record.errors import EpisodeError

    store = EpisodeStore.create(tmp_path / "s")
    for i in range(3):
        ep = scripted_pour(episode_id=f"ep-{i}", trial=i)
        store.add(ep.meta, ep.world, ep.contacts, ep.inputs)
    (store.path / "ep-1" / "contacts.parquet").write_bytes(b"not parquet")
    skipped = []
    assert [e.episode_id for e in iter_store(store, skipped=skipped)] == ["ep-0", "ep-2"]
    assert skipped == [("ep-1", skipped[0][1])]
    assert skipped[0][1].startswith("contacts.parquet: cannot be read as Parquet")
    with pytest.raises(ValueError, match="no episode store at"):
        iter_store(tmp_path / "nope")
    (store.path / "store.json").write_text("[]")
    with pytest.raises(EpisodeError, match="store.json: is not a taskgames episode store"):
        iter_store(store.path)

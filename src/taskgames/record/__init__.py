"""Recording: monitors of MuJoCo world and contact states, episode files and the episode store.

Import from the submodules (``taskgames.record.episode``, ``.store``, ``.world_monitor``,
``.contact_monitor``, ``.input_log``); the names below are re-exported for convenience.
"""

from taskgames.record.episode import Episode, read_episode, write_episode
from taskgames.record.errors import EpisodeError
from taskgames.record.meta import check_meta, now_iso
from taskgames.record.store import EpisodeStore

__all__ = ["Episode", "EpisodeError", "EpisodeStore", "check_meta", "now_iso", "read_episode",
           "write_episode"]

"""The episode schema: the contract between the simulator, the store and everything downstream.

An episode is one directory::

    <store>/<episode_id>/
        meta.json          EpisodeMeta as JSON (written last; ``status`` says if it is complete)
        world.parquet      WORLD_SCHEMA   one row per (time, obj) whenever obj's state changed
        contacts.parquet   CONTACT_SCHEMA one row per (time, o1, o2) whenever that pair changed
        inputs.parquet     INPUT_SCHEMA   the input stream that drove the hand (for replay)

Logging is *on change* (as the paper's monitors): a world row for ``obj`` at time ``t`` holds
until the next row for ``obj``. Every object gets a row at the first and at the last recorded
step, so every state is defined on ``[t_begin, t_end]``. A contact pair gets a row when it starts,
whenever its values change by more than the tolerances, and a closing row with ``num == 0`` when
it ends. ``o1 < o2`` in lexicographic order; ``force``/``torque`` act on ``o1`` (from ``o2``),
in the world frame, summed over the pair's contact points; ``normal`` is the force-weighted mean
contact normal pointing from ``o1`` to ``o2`` (unit length, or zero when the force is zero).

Units are SI: seconds, metres, radians, newtons. Quaternions are (w, x, y, z), MuJoCo's order.
"""

from __future__ import annotations

import pyarrow as pa

SCHEMA_VERSION = 1

_F32 = pa.float32()


def _vec(prefix: str, axes: str = "xyz", dtype: pa.DataType = _F32) -> list[pa.Field]:
    return [pa.field(f"{prefix}_{a}", dtype, nullable=False) for a in axes]


WORLD_SCHEMA = pa.schema(
    [
        pa.field("time", pa.float64(), nullable=False),
        pa.field("obj", pa.dictionary(pa.int32(), pa.string()), nullable=False),
        *_vec("pos"),
        *_vec("quat", "wxyz"),
        *_vec("lin_vel"),
        *_vec("ang_vel"),
        *_vec("bbox_min"),
        *_vec("bbox_max"),
    ]
)
"""World states ⟨time, obj, pos, orient, lin_vel, ang_vel, bbox⟩; bbox is the world-axis-aligned
bounding box of the body's geoms."""

CONTACT_SCHEMA = pa.schema(
    [
        pa.field("time", pa.float64(), nullable=False),
        pa.field("o1", pa.dictionary(pa.int32(), pa.string()), nullable=False),
        pa.field("o2", pa.dictionary(pa.int32(), pa.string()), nullable=False),
        pa.field("num", pa.int32(), nullable=False),
        *_vec("force"),
        *_vec("torque"),
        *_vec("normal"),
    ]
)
"""Contact states ⟨time, o1, o2, num, force, torque, normal⟩ per body pair."""

INPUT_SCHEMA = pa.schema(
    [
        pa.field("time", pa.float64(), nullable=False),
        *_vec("target_pos", dtype=pa.float64()),
        *_vec("target_quat", "wxyz", dtype=pa.float64()),
        pa.field("grip", pa.float64(), nullable=False),
    ]
)
"""The hand's target pose and grip command (0 open .. 1 closed) as the input source gave them.
A row holds until the next one; replay feeds them back at the same times. Float64 so that a
replay feeds the controller bit-identical commands (the run is then bit-identical too)."""

WORLD_VECTORS = ("pos", "quat", "lin_vel", "ang_vel", "bbox_min", "bbox_max")
CONTACT_VECTORS = ("force", "torque", "normal")

# Object types written to meta.json["objects"]; the knowledge base's hasType/2 reads them.
OBJECT_TYPES = ("hand", "container", "surface", "particle", "liquid", "furniture", "robot", "tool")

META_KEYS = {
    "schema_version": "int, SCHEMA_VERSION",
    "episode_id": "str, unique in the store, also the directory name",
    "game": "str, a key of taskgames.games.GAMES, e.g. 'pour-no-spill'",
    "condition": "dict, e.g. {'viscosity': 3, 'container': 'mug', 'fill_level': 2}",
    "trial": "int, 0-based index of the trial in its session",
    "player": "str, e.g. 'scripted' or 'web:<anonymous id>'",
    "seed": "int, the seed of the episode's numpy.random.Generator",
    "versions": "dict, {'taskgames': .., 'mujoco': .., 'numpy': ..}",
    "model_xml": "str, the compiled MJCF of the scene (MjSpec.to_xml())",
    "timestep": "float, physics step in seconds",
    "tolerances": "dict, change thresholds of the monitors in SI units",
    "objects": (
        "dict name -> {'type': one of OBJECT_TYPES, ...geometry}; see OBJECT_GEOMETRY"
    ),
    "t_begin": "float, first recorded time (s)",
    "t_end": "float, last recorded time (s)",
    "status": "'complete' | 'abandoned' | 'failed'",
    "score": "dict, the game's score, e.g. {'spilled': 3, 'on_maker': 40, 'in_container': 7}",
    "created": "str, ISO 8601 UTC time the episode was written",
}
"""Keys of meta.json. Downstream code may rely on every key being present."""

OBJECT_GEOMETRY = {
    "container": "{'inner': {'radius': r, 'bottom': z0, 'top': z1}, 'opening_radius': r_open}: "
    "inner volume as a cylinder about the body's z axis (its up axis), in the body frame",
    "surface": "{'plate': {'radius': R, 'top': z, 'rim_height': h}}: the pancake maker's plate, "
    "a disc about the body z axis whose top face is at z in the body frame",
    "furniture": "{'top': z}: world height of the table top",
    "particle": "{'radius': r, 'part_of': 'mix'}",
    "liquid": "{'members': [particle names]}: not a body; the mix its particles are part of",
    "hand": "{}",
}
"""Extra keys of meta.json["objects"][name] by type; all lengths in metres."""

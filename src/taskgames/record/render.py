"""Render an episode to a GIF offscreen, from its recorded world states."""

from __future__ import annotations

import logging
from pathlib import Path

import mujoco
import numpy as np

log = logging.getLogger(__name__)


def _free_joint_of(model: mujoco.MjModel, body: int) -> int | None:
    j = model.body_jntadr[body]
    if j >= 0 and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
        return int(model.jnt_qposadr[j])
    return None


def render_episode(episode, out: str | Path, *, fps: int = 20, width: int = 320,
                   height: int = 240, speed: float = 1.0) -> Path:
    """Write a GIF of ``episode`` (a ``record.Episode``) to ``out``; returns the path.

    Frames show the logged world (sample and hold of the on-change states), not a re-run, so
    what you see is what the timelines are built from. Needs an offscreen GL (MUJOCO_GL=osmesa
    or egl).
    """
    from PIL import Image

    meta = episode.meta
    model = mujoco.MjModel.from_xml_string(meta["model_xml"])
    data = mujoco.MjData(model)
    tracks = []
    for name in episode.objects():
        try:
            b = model.body(name).id
        except KeyError:
            continue
        adr = _free_joint_of(model, b)
        if adr is not None:
            tracks.append((adr, episode.object_states(name)))
    t0, t1 = float(meta["t_begin"]), float(meta["t_end"])
    times = np.arange(t0, t1, speed / fps)
    frames = []
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [-0.08, -0.03, 0.82]
    cam.distance, cam.azimuth, cam.elevation = 0.95, 120.0, -28.0
    with mujoco.Renderer(model, height, width) as r:
        for t in times:
            for adr, st in tracks:
                i = max(int(np.searchsorted(st["time"], t, side="right")) - 1, 0)
                data.qpos[adr:adr + 3] = st["pos"][i]
                data.qpos[adr + 3:adr + 7] = st["quat"][i]
            mujoco.mj_kinematics(model, data)
            r.update_scene(data, camera=cam)
            frames.append(Image.fromarray(r.render()))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=int(1000 / fps),
                   loop=0, optimize=False)
    log.info("wrote %d frames to %s", len(frames), out)
    return out

"""Videos of evaluation episodes: offscreen MuJoCo rendering, a GIF in the run directory, the same file in W&B.

Extends TorchRL's ``EnvBase.rollout`` through its ``callback`` hook: after every step the callback renders the
sub-env's ``MjData`` with a :class:`mujoco.Renderer`. Rendering needs an OpenGL backend chosen before MuJoCo is
imported; headless machines use ``MUJOCO_GL=egl``. :func:`check_rendering` turns a missing backend into one line.
GIFs are written with Pillow (already required by matplotlib), so no video encoder is needed; W&B logs the file as a
``wandb.Video``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from hrlfd.rendering import check_rendering as check_rendering


class MujocoFrames:
    """A rollout callback that renders ``model``/``data`` after each step from ``camera`` (flipped if asked).

    ``shadows=False`` (the default) turns the scene's shadows and reflections off: on a software OpenGL (Mesa's
    llvmpipe, what ``MUJOCO_GL=egl`` gives a machine without a GPU) they are most of a frame's cost, and the
    agent's motion reads the same without them (timings: ``docs/results/micro_benchmarks.md``)."""

    def __init__(
        self,
        model,
        data,
        *,
        camera: str | int = -1,
        height: int = 240,
        width: int = 320,
        flip=False,
        shadows: bool = False,
    ):
        import mujoco

        self.data, self.camera, self.flip = data, camera, flip
        self.renderer = mujoco.Renderer(model, height, width)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            self.renderer.scene.flags[flag] = shadows
        self.frames: list[np.ndarray] = []

    def capture(self) -> None:
        self.renderer.update_scene(self.data, camera=self.camera)
        frame = self.renderer.render()
        self.frames.append(np.ascontiguousarray(frame[::-1] if self.flip else frame))

    def __call__(self, env: EnvBase, td) -> None:
        self.capture()

    def close(self) -> None:
        self.renderer.close()


class BatchFrames(MujocoFrames):
    """:class:`MujocoFrames` of simulation ``index`` of a :class:`mujoco.batch.Batch` (the batched Ant envs): before
    each frame its state is copied into an ``MjData`` of ``model`` and ``mj_forward`` computes the poses.
    ``track``: a body id the camera follows from ``distance``, looking nearly straight down (over the walls)."""

    def __init__(self, model, sim, index: int = 0, *, track: int | None = None, distance: float = 16.0, **kw):
        import mujoco

        self.model, self.sim, self.index = model, sim, index
        if track is not None:
            cam = mujoco.MjvCamera()
            cam.type, cam.trackbodyid = mujoco.mjtCamera.mjCAMERA_TRACKING, track
            cam.distance, cam.elevation, cam.azimuth = distance, -75.0, 90.0
            kw["camera"] = cam
        super().__init__(model, mujoco.MjData(model), **kw)

    def capture(self) -> None:
        import mujoco

        self.sim.get_data(self.index, self.data)
        mujoco.mj_forward(self.model, self.data)
        super().capture()


@torch.no_grad()
def record_episode(
    env: EnvBase, policy: Callable, max_steps: int, frames: MujocoFrames
) -> tuple[np.ndarray, float, bool]:
    """One evaluation episode of ``policy`` on the single-env ``env`` (batch [1]): its frames (T+1, H, W, 3) uint8,
    return and whether it terminated (reached the goal). The first frame is the reset state."""
    with set_exploration_type(ExplorationType.RANDOM):  # as hrlfd.evaluate.evaluate
        td = env.reset()
        frames.capture()
        td = env.rollout(
            max_steps,
            policy,
            tensordict=td,
            auto_reset=False,
            break_when_any_done=True,
            callback=frames,
        )
    reward = float(td["next", "reward"].sum())
    terminated = bool(td["next", "terminated"].any())
    return np.stack(frames.frames), reward, terminated


def save_gif(frames: np.ndarray, path: str | os.PathLike, fps: int = 20) -> Path:
    """Frames (T, H, W, 3) uint8 as a looping GIF at ``fps``."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return path

"""Compatibility shim: metaworld 3.0.x with MuJoCo ≥ 3.17 (the project pins mujoco 4.0.1 + metaworld 3.0.0).

It patches two upstream bugs in ``metaworld.sawyer_xyz_env`` with class-level monkeypatches. Each patch has its
own version guard (:func:`needed_patches`); :func:`apply_metaworld_compat` applies the needed ones, is
idempotent, and is a no-op (metaworld not even imported) when none is needed.

1. ``"mocap_welds"`` — **weld rows of 11 written into rows of 12.** ``SawyerMocapBase.reset_mocap_welds``
   assigns an 11-value array (anchor 3, relpose pos 3 + quat 4, torquescale 1) to every weld row of
   ``model.eq_data``. MuJoCo 3.17.0 raised ``mjNEQDATA`` from 11 to 12 (``eq_data[11]`` marks body welds whose
   relpose ``mj_setConst`` recomputes), so with mujoco ≥ 3.17 every Meta-World env construction fails with
   ``ValueError: could not broadcast input array from shape (11,) into shape (12,)``. The replacement writes the
   same 11 values and zeros the remaining columns (``eq_data[11] = 0`` is what MuJoCo's changelog prescribes to
   set a weld's relative pose directly). metaworld 3.1.1, the latest release, has the same code and pins
   ``mujoco==3.3.0`` instead. Guard: metaworld 3.0.x and mujoco ≥ 3.17.
2. ``"observation_space"`` — **stale observation space.** ``SawyerXYZEnv.set_task`` switches the env to fully
   observable (MT1 tasks carry ``partially_observable=False``) and invalidates the cached
   ``sawyer_observation_space``, but never reassigns ``observation_space``, which keeps the goal bounds ``[0, 0]``
   it was built with. The goal in ``obs[36:39]`` then lies outside the space: gymnasium's checker warns and
   TorchRL's ``check_env_specs`` fails. The replacement ``set_task`` calls the original and then sets
   ``observation_space = sawyer_observation_space``. This bug does not depend on MuJoCo. Guard: metaworld 3.0.x.

Another metaworld line gets no patch: its code may differ, so re-check it before widening a guard.
"""

from __future__ import annotations

import importlib.metadata
import re
from typing import Any

import numpy as np

#: First MuJoCo release with ``mjNEQDATA == 12`` (see the 3.17.0 entry of MuJoCo's changelog).
MUJOCO_NEQDATA_12 = (3, 17)
#: The metaworld release line whose ``sawyer_xyz_env`` this shim was written against.
METAWORLD_LINE = (3, 0)
PATCHES = ("mocap_welds", "observation_space")
#: The 11 weld parameters Meta-World writes: anchor (0, 0, 0), relpose pos (0, 0, 0), relpose quat (-1, 0, 0, 0),
#: torquescale 5.
_MOCAP_WELD = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 5.0])
_PATCH_MARK = "_hrlfd_compat"


def _version_tuple(version: str) -> tuple[int, ...]:
    """``"4.0.1"`` → ``(4, 0, 1)``; stops at the first non-numeric part (``"3.17.0rc1"`` → ``(3, 17)``)."""
    parts = []
    for part in version.split("."):
        match = re.match(r"\d+", part)
        if match is None:
            break
        parts.append(int(match.group()))
        if match.end() != len(part):
            break
    return tuple(parts)


def installed_versions() -> tuple[str, str]:
    """``(mujoco version, metaworld version)`` as installed (distribution metadata, no import); ``"0"`` if absent."""

    def version(dist: str) -> str:
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            return "0"

    return version("mujoco"), version("metaworld")


def needed_patches(
    mujoco_version: str | None = None, metaworld_version: str | None = None
) -> tuple[str, ...]:
    """The version guards: which of :data:`PATCHES` the given (default: installed) versions need."""
    if mujoco_version is None or metaworld_version is None:
        installed_mj, installed_mw = installed_versions()
        mujoco_version, metaworld_version = mujoco_version or installed_mj, metaworld_version or installed_mw
    mj, mw = _version_tuple(mujoco_version), _version_tuple(metaworld_version)
    if mw[:2] != METAWORLD_LINE:
        return ()
    return ("mocap_welds", "observation_space") if mj >= MUJOCO_NEQDATA_12 else ("observation_space",)


def needs_metaworld_compat(mujoco_version: str | None = None, metaworld_version: str | None = None) -> bool:
    """True iff :func:`needed_patches` is non-empty (for the pinned mujoco 4.0.1 + metaworld 3.0.0: both)."""
    return bool(needed_patches(mujoco_version, metaworld_version))


def _wrap_reset_mocap_welds(original: Any) -> Any:
    def reset_mocap_welds(self: Any) -> None:
        """Resets the mocap welds (hrlfd compat: the 11 Meta-World values, zero-padded to the row length)."""
        import mujoco

        model = self.model
        if model.nmocap > 0 and model.eq_data is not None:
            row = np.zeros(model.eq_data.shape[1])
            row[: len(_MOCAP_WELD)] = _MOCAP_WELD
            for i in range(model.eq_data.shape[0]):
                if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                    model.eq_data[i] = row

    setattr(reset_mocap_welds, _PATCH_MARK, original)
    return reset_mocap_welds


def _wrap_set_task(original: Any) -> Any:
    def set_task(self: Any, task: Any) -> None:
        """``SawyerXYZEnv.set_task``, then refresh ``observation_space`` from the (recomputed) sawyer space."""
        original(self, task)
        self.observation_space = self.sawyer_observation_space

    set_task.__doc__ = (original.__doc__ or "") + "\n\n(hrlfd compat: also refreshes ``observation_space``.)"
    setattr(set_task, _PATCH_MARK, original)
    return set_task


def _targets() -> dict[str, tuple[type, str, Any]]:
    from metaworld import sawyer_xyz_env as sxe

    return {
        "mocap_welds": (sxe.SawyerMocapBase, "reset_mocap_welds", _wrap_reset_mocap_welds),
        "observation_space": (sxe.SawyerXYZEnv, "set_task", _wrap_set_task),
    }


def applied_patches() -> tuple[str, ...]:
    """Which of :data:`PATCHES` this process's ``metaworld.sawyer_xyz_env`` currently carries."""
    return tuple(
        name for name, (cls, attr, _) in _targets().items() if hasattr(getattr(cls, attr), _PATCH_MARK)
    )


def apply_metaworld_compat(force: bool = False) -> tuple[str, ...]:
    """Apply the patches the installed versions need (all of them if ``force``); return the ones applied.

    Idempotent: a patch already in place is not wrapped again. With nothing needed this returns ``()`` without
    importing metaworld.
    """
    names = PATCHES if force else needed_patches()
    if not names:
        return ()
    targets = _targets()
    for name in names:
        cls, attr, wrap = targets[name]
        if not hasattr(getattr(cls, attr), _PATCH_MARK):
            setattr(cls, attr, wrap(getattr(cls, attr)))
    return applied_patches()


def revert_metaworld_compat() -> None:
    """Undo :func:`apply_metaworld_compat` (restores metaworld's own methods); a no-op when nothing is patched."""
    for cls, attr, _ in _targets().values():
        original = getattr(getattr(cls, attr), _PATCH_MARK, None)
        if original is not None:
            setattr(cls, attr, original)

"""Whether MuJoCo can render offscreen here (``video=true``), checked while the config is validated. The backend
is chosen before MuJoCo is imported; headless machines use ``MUJOCO_GL=egl``. glfw (MuJoCo's default) without a
display server is answered at once, before torch and MuJoCo load."""

from __future__ import annotations

import os
import sys
import warnings

from hrlfd.errors import HrlfdError


def check_rendering() -> None:
    """Raise a one-line :class:`HrlfdError` unless MuJoCo can render offscreen here.

    torch's compiler stack (``torch._dynamo``, which tensordict imports) is loaded first: imported after an EGL
    context exists (Mesa's llvmpipe), it crashes the process (SIGSEGV), and a video run imports it anyway.
    """
    chosen = os.environ.get("MUJOCO_GL", "")
    backend = chosen or "default (glfw)"
    if chosen in ("", "glfw") and not _has_display():
        raise _no_offscreen(backend, "glfw needs a display: neither DISPLAY nor WAYLAND_DISPLAY is set")
    import tensordict  # noqa: F401

    # isort: split
    import mujoco

    try:
        with warnings.catch_warnings():  # glfw warns before it fails; the error below says it all
            warnings.simplefilter("ignore")
            model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
            with mujoco.Renderer(model, 8, 8) as renderer:
                renderer.update_scene(mujoco.MjData(model))
                renderer.render()
    except Exception as e:  # no display / no EGL: whatever the backend raises
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise _no_offscreen(backend, first) from None


def _has_display() -> bool:
    """Whether glfw has a display server to open a window on (X11 or Wayland; always on macOS and Windows)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _no_offscreen(backend: str, why: str) -> HrlfdError:
    return HrlfdError(
        f"video=true needs offscreen rendering, which failed with MUJOCO_GL={backend} ({why}); set MUJOCO_GL=egl"
    )

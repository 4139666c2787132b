"""Whether MuJoCo can render offscreen here (``video=true``), checked while the config is validated. The backend
is chosen before MuJoCo is imported; headless machines use ``MUJOCO_GL=egl``."""

from __future__ import annotations

import os
import warnings

from hrlfd.errors import HrlfdError


def check_rendering() -> None:
    """Raise a one-line :class:`HrlfdError` unless MuJoCo can render offscreen here.

    torch's compiler stack (``torch._dynamo``, which tensordict imports) is loaded first: imported after an EGL
    context exists (Mesa's llvmpipe), it crashes the process (SIGSEGV), and a video run imports it anyway.
    """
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
        backend = os.environ.get("MUJOCO_GL", "") or "default (glfw)"
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise HrlfdError(
            f"video=true needs offscreen rendering, which failed with MUJOCO_GL={backend} ({first}); "
            "set MUJOCO_GL=egl"
        ) from None

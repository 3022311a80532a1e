"""Which OpenGL MuJoCo renders with, chosen before anything imports MuJoCo.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, and refuses to import at all
for a value it does not know; robofarm imports MuJoCo nearly everywhere, so the choice is
made here, from ``robofarm/__init__.py``. A machine without a display (a farm node, a
container, CI) gets EGL, else OSMesa, so ``robofarm render`` works headless with nothing
set; a display keeps MuJoCo's default (GLFW). A value MuJoCo would refuse is replaced by
``disable`` so that everything but rendering still works, and rendering then says which
value was refused (``refused``).
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["VALID", "choose", "refused"]

VALID = frozenset(
    {"", "enable", "enabled", "on", "true", "1", "glfw", "glx", "egl", "osmesa"}
    | {"disable", "disabled", "off", "false", "0"}
)
"""The values MuJoCo accepts on Linux (``mujoco/rendering/classic/gl_context.py``)."""

_LIBRARIES = {"egl": ("libEGL.so.1", "libEGL.so"), "osmesa": ("libOSMesa.so.8", "libOSMesa.so")}
_refused: str | None = None


def _loads(names: tuple[str, ...]) -> bool:
    for name in names:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def choose() -> None:
    """Set ``MUJOCO_GL`` for this process and its children; idempotent, never raises."""
    global _refused
    value = os.environ.get("MUJOCO_GL")
    if value is not None:
        if value.lower().strip() not in VALID:
            _refused = value
            os.environ["MUJOCO_GL"] = "disable"
        return
    if not sys.platform.startswith("linux") or os.environ.get("DISPLAY"):
        return
    if os.environ.get("WAYLAND_DISPLAY"):
        return
    for backend, names in _LIBRARIES.items():
        if _loads(names):
            os.environ["MUJOCO_GL"] = backend
            return


def refused() -> str | None:
    """The ``MUJOCO_GL`` value replaced by ``disable`` because MuJoCo would refuse it."""
    return _refused

"""Pick an offscreen OpenGL backend for MuJoCo on a machine without a display.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and defaults to GLFW, which
needs a display. On a headless machine (Linux, no ``DISPLAY`` or ``WAYLAND_DISPLAY``) with
``MUJOCO_GL`` unset, :func:`select_backend` chooses EGL when an EGL device is found, else OSMesa
when its library is installed, and sets ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM`` when unset) to
it. It must run before ``mujoco`` is imported; :mod:`shared_control.sim` calls it first thing.
A user's own ``MUJOCO_GL`` always wins, and so does a display.

The probes use :mod:`ctypes` only (no OpenGL import, no context): EGL counts its devices with
``eglQueryDevicesEXT``; OSMesa is looked up by library name.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

__all__ = ["egl_available", "osmesa_available", "select_backend"]


def egl_available() -> bool:
    """Whether libEGL loads and reports at least one device (``eglQueryDevicesEXT``)."""
    for name in ("libEGL.so.1", ctypes.util.find_library("EGL")):
        if not name:
            continue
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            continue
        try:
            get_proc = lib.eglGetProcAddress
        except AttributeError:
            return False
        get_proc.restype = ctypes.c_void_p
        get_proc.argtypes = [ctypes.c_char_p]
        addr = get_proc(b"eglQueryDevicesEXT")
        if not addr:
            return False
        query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                                 ctypes.POINTER(ctypes.c_int))(addr)
        devices = (ctypes.c_void_p * 4)()
        count = ctypes.c_int(0)
        return bool(query(4, devices, ctypes.byref(count))) and count.value > 0
    return False


def osmesa_available() -> bool:
    """Whether the OSMesa library is installed (``apt-get install libosmesa6``)."""
    return ctypes.util.find_library("OSMesa") is not None


def select_backend(environ: dict | None = None) -> str | None:
    """Set ``MUJOCO_GL`` to ``egl`` or ``osmesa`` on a headless Linux machine, if unset.

    Parameters
    ----------
    environ : dict, optional
        The environment to read and update (default :data:`os.environ`).

    Returns
    -------
    str or None
        The backend chosen, or None when nothing was changed: ``MUJOCO_GL`` is already set,
        a display is present, the system is not Linux, ``mujoco`` was already imported (too
        late: its backend is fixed), or neither EGL nor OSMesa is available.
    """
    env = os.environ if environ is None else environ
    if env.get("MUJOCO_GL") or env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return None
    if not sys.platform.startswith("linux") or "mujoco" in sys.modules:
        return None
    for name, probe in (("egl", egl_available), ("osmesa", osmesa_available)):
        if probe():
            env["MUJOCO_GL"] = name
            platform = env.get("PYOPENGL_PLATFORM")
            if not platform:
                env["PYOPENGL_PLATFORM"] = name
            return name
    return None

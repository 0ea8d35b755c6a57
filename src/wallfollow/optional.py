"""The optional dependencies, imported in this one place, each failing with the line that installs it.

Bottom layer (beside ``errors.py``): any module may call these, so no two modules need each other just to
share an import helper. Each import happens when first called, so a module that may need pygame or Ray
costs nothing until it does. The extras are declared in ``pyproject.toml``.
"""

from __future__ import annotations

import importlib
import os
import sys
from types import ModuleType

from wallfollow.errors import WallfollowError

# What an MP4 needs besides imageio; said when writing one fails.
MP4_BACKEND_HINT = "MP4 needs imageio-ffmpeg or av: pip install imageio-ffmpeg, or record a .gif"


def install_hint(extra: str) -> str:
    """The command that installs ``extra``, as the errors say it."""
    return f"pip install 'wallfollow[{extra}]'"


def _load(module: str, package: str, extra: str, needed_by: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except ImportError:
        raise WallfollowError(f"{needed_by} needs {package}: {install_hint(extra)}") from None


def import_pygame(needed_by: str = "the viewer") -> ModuleType:
    """pygame (without its support banner) for a window, SDL's video driver chosen from the session, or a
    WallfollowError saying how to install it or that there is no display."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    choose_sdl_video_driver(needed_by)
    return _load("pygame", "pygame", "viewer", needed_by)


def choose_sdl_video_driver(needed_by: str) -> None:
    """On Linux, tell SDL the session's video driver unless the user has (``SDL_VIDEODRIVER``): X11 when
    only ``DISPLAY`` is set, so that SDL does not probe for Wayland where there is none (libwayland then
    prints "XDG_RUNTIME_DIR is invalid" twice); with no display at all, say so rather than run a window
    nobody can see."""
    if not sys.platform.startswith("linux") or os.environ.get("SDL_VIDEODRIVER"):
        return
    if os.environ.get("WAYLAND_DISPLAY"):
        return  # SDL picks Wayland or X11 itself
    if os.environ.get("DISPLAY"):
        os.environ["SDL_VIDEODRIVER"] = "x11"
        return
    raise WallfollowError(
        f"{needed_by} needs a display and neither DISPLAY nor WAYLAND_DISPLAY is set: record a video "
        "instead (wallfollow view RUN --record OUT.gif), or set SDL_VIDEODRIVER=dummy to run unseen"
    )


def import_imageio(needed_by: str = "recording MP4") -> ModuleType:
    """imageio's v2 API (its ``get_writer`` streams frames to ffmpeg), or a WallfollowError saying how to
    install it."""
    return _load("imageio.v2", "imageio", "viewer", needed_by)


def import_ray(needed_by: str = "--backend ray") -> ModuleType:
    """Ray, or a WallfollowError saying how to install it."""
    return _load("ray", "ray", "ray", needed_by)

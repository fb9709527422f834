"""PyBullet, imported without the build-time banner that its C module prints to stderr on import.

Every module of the package takes PyBullet from here (``from chase_escape.robots.bullet import
pybullet as p``), so that no ``chase-escape`` command, ``--help`` included, and no script that
imports the env opens its output with ``pybullet build time: ...``.
"""

from __future__ import annotations

import ctypes
import os
import sys


def _import_quietly():
    """Import ``pybullet`` with file descriptor 2 pointed at ``os.devnull`` (an import error is a
    Python exception, raised after the descriptor is back); the C library's buffers are flushed
    before it comes back, so the banner cannot surface later."""
    try:
        sys.stderr.flush()
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (a notebook, a captured stream)
        import pybullet

        return pybullet
    saved, devnull = os.dup(fd), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        import pybullet

        try:
            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):  # no C library to flush (e.g. Windows): nothing buffered there
            pass
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
    return pybullet


pybullet = _import_quietly()

__all__ = ["pybullet"]

"""Dropping numba's on-disk kernel cache when any kernel's source has changed.

numba keys a cached kernel on its own file's modification time and size only. A kernel that
calls a kernel of another file carries that kernel's machine code inside its own cache entry,
so after an edit of ``settle.py`` the cached ``sim.py`` kernels run the old settle: silently,
with the old physics and the old speed. This module keeps one fingerprint of every source file
of the compiled packages (``envs`` and ``planners``) and, when it changes, deletes their
cached kernels, so that the next call compiles them against the code as it is.

An installed package never changes under its cache, so this costs one hash of the sources per
process (about 2 ms). Where the folders are read-only the cache lives elsewhere (numba's
fallback directory) and this does nothing.

This module never imports gymnasium.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

COMPILED_PACKAGES = ("envs", "planners")
"""The package folders, beside ``envs``, whose modules hold ``njit(cache=True)`` kernels."""
STAMP_NAME = "kernel-sources.sha256"
"""The fingerprint's file, in ``envs/__pycache__``."""


def _folders(root: Path) -> list[Path]:
    return [root / name for name in COMPILED_PACKAGES if (root / name).is_dir()]


def sources_fingerprint(root: Path) -> str:
    """SHA-256 of every ``.py`` file's path and bytes under the compiled package folders."""
    digest = hashlib.sha256()
    for folder in _folders(root):
        for path in sorted(folder.rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale_kernels(root: Path | None = None) -> bool:
    """Delete the cached kernels under ``root``'s compiled packages if their sources changed
    since the fingerprint was written, then write it. Whether any were deleted.

    :param root: the folder that holds ``envs`` and ``planners`` (default: this file's parent's).
    """
    root = Path(__file__).resolve().parent.parent if root is None else root
    try:
        fingerprint = sources_fingerprint(root)
        stamp = root / "envs" / "__pycache__" / STAMP_NAME
        if stamp.is_file() and stamp.read_text().strip() == fingerprint:
            return False
        dropped = False
        for folder in _folders(root):
            for cached in folder.rglob("__pycache__/*.nb[ic]"):
                cached.unlink(missing_ok=True)
                dropped = True
        stamp.parent.mkdir(exist_ok=True)
        # Written beside, then renamed: another process reading it meanwhile sees the old or the new.
        partial = stamp.with_name(f"{STAMP_NAME}.{os.getpid()}.tmp")
        partial.write_text(fingerprint + "\n")
        partial.replace(stamp)
        return dropped
    except (OSError, ValueError):  # read-only, or an unreadable stamp or name: leave the cache to numba
        return False

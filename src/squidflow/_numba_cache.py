"""Point numba's on-disk cache at a folder keyed by the package's source.

numba's cache of a compiled function is invalidated when *its own* file
changes, not when a function it inlines from another file changes: an edited
kernel could silently keep running its old compiled code.  squidflow therefore
keys the whole cache by a hash of all its modules that use numba, so any change
to any of them recompiles everything once.  A user's own ``NUMBA_CACHE_DIR`` is
respected (a subfolder keyed the same way is used inside it).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def source_hash() -> str:
    """Hash of every package module that uses numba (the others cannot affect compiled code)."""
    root = Path(__file__).parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"numba" not in text or path.name == "_numba_cache.py":
            continue
        h.update(path.relative_to(root).as_posix().encode())
        h.update(text)
    return h.hexdigest()[:16]


def configure() -> Path:
    from .cache import default_cache_dir

    root = os.environ.get("SQUIDFLOW_USER_NUMBA_CACHE_DIR")
    if root is None:  # first import in this process tree: the user's choice, else our default
        root = os.environ.get("NUMBA_CACHE_DIR") or str(default_cache_dir() / "numba")
        # child processes (workers, subprocess tests) inherit the same root
        os.environ["SQUIDFLOW_USER_NUMBA_CACHE_DIR"] = root
    root = Path(root)
    path = root / f"squidflow-{source_hash()}"
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    if "numba" in sys.modules:  # numba already imported: set its runtime config too
        from numba.core import config

        config.CACHE_DIR = str(path)
    return path

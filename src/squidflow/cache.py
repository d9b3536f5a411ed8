"""A small on-disk cache of NumPy arrays, keyed by a config hash.

Each entry is a folder ``<root>/<kind>-<key[:20]>/`` holding one ``.npz`` file per
named group plus ``meta.json`` with the full key, the format version and the
SHA-256 of every file.  Files are written to a temporary name and renamed, so a
crash never leaves a half-written entry that looks valid.  On read, a missing
file, a wrong key or version, or a checksum mismatch counts as a miss, and the
caller rebuilds (the reason is reported).

The root is ``$SQUIDFLOW_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/squidflow``,
else ``~/.cache/squidflow``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["ArrayCache", "default_cache_dir"]

FORMAT_VERSION = 1


def default_cache_dir() -> Path:
    env = os.environ.get("SQUIDFLOW_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "squidflow"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class ArrayCache:
    """One cache entry: groups of named arrays under a key.

    Parameters
    ----------
    kind : short label for the folder name (e.g. ``"flow"``)
    key : the full hash the entry must match
    root : cache root folder (default :func:`default_cache_dir`)
    """

    def __init__(self, kind: str, key: str, root: str | Path | None = None):
        self.key = key
        self.root = Path(root) if root is not None else default_cache_dir()
        self.dir = self.root / f"{kind}-{key[:20]}"
        self.last_status = "unused"

    def _meta(self) -> dict:
        path = self.dir / "meta.json"
        if not path.is_file():
            return {}
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return {}

    def load(self, group: str) -> dict[str, np.ndarray] | None:
        """The arrays of ``group``, or None (``last_status`` says why)."""
        path = self.dir / f"{group}.npz"
        meta = self._meta()
        if not path.is_file():
            self.last_status = f"miss ({group}: not cached)"
            return None
        if meta.get("key") != self.key or meta.get("version") != FORMAT_VERSION:
            self.last_status = f"stale ({group}: key or format version differs)"
            return None
        if meta.get("sha256", {}).get(group) != _sha256(path):
            self.last_status = f"corrupted ({group}: checksum mismatch)"
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, KeyError, EOFError) as exc:  # unreadable archive
            self.last_status = f"corrupted ({group}: {type(exc).__name__})"
            return None
        self.last_status = "hit"
        return arrays

    def store(self, group: str, arrays: dict[str, np.ndarray]) -> None:
        """Write ``group`` atomically and record its checksum."""
        path = self.dir / f"{group}.npz"
        _atomic_write(path, lambda fh: np.savez(fh, **arrays))
        meta = self._meta()
        if meta.get("key") != self.key or meta.get("version") != FORMAT_VERSION:
            meta = {"key": self.key, "version": FORMAT_VERSION, "sha256": {}}
        meta["sha256"][group] = _sha256(path)
        text = json.dumps(meta, indent=1).encode()
        _atomic_write(self.dir / "meta.json", lambda fh: fh.write(text))

"""Point numba's on-disk cache at a folder keyed by the package's source.

numba's cache of a compiled function is invalidated when *its own* file
changes, not when a function it inlines from another file changes, nor when a
constant it reads from another module does: an edited kernel could silently
keep running its old compiled code.  squidflow therefore keys the whole cache
by a hash of every module that imports numba and, transitively, every package
module those import (:func:`hashed_modules`), so any change to any of them
recompiles everything once, while editing the command line or a figure
recompiles nothing.  A user's own ``NUMBA_CACHE_DIR`` is respected (a subfolder
keyed the same way is used inside it).
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from pathlib import Path

#: A module that uses numba imports it (``import numba`` or ``from numba ...``).
_IMPORTS_NUMBA = re.compile(r"^\s*(import numba|from numba)\b", re.M)


#: ``from .x import a, b`` / ``from squidflow.x import (a, b)`` (read as text: parsing is 20× slower
#: and this runs at every import of squidflow).
_FROM = re.compile(r"^[ \t]*from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+(squidflow[\w.]*)", re.M)


def _package_imports(path: Path, root: Path) -> set[Path]:
    """The package's own modules that the module at ``path`` imports (relative or ``squidflow.``)."""
    package = list(path.relative_to(root).parts[:-1])  # the package a relative import starts from
    text = path.read_text(encoding="utf-8")
    found: set[Path] = set()

    def add(mod: list[str]) -> None:
        base = root.joinpath(*mod) if mod else root
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.is_file():
                found.add(cand)

    for dots, module, names in _FROM.findall(text):
        parts = [p for p in module.split(".") if p]
        if dots:
            mod = package[: len(package) - (len(dots) - 1)] + parts
        elif parts and parts[0] == "squidflow":
            mod = parts[1:]
        else:
            continue
        add(mod)
        for name in names.strip("()").replace("\n", " ").split(","):  # ``from . import integrator``
            word = name.split()
            if word:
                add(mod + [word[0]])
    for module in _IMPORT.findall(text):
        add(module.split(".")[1:])
    return found


def hashed_modules() -> list[Path]:
    """The package modules that can affect compiled code, sorted.

    Those are the modules that import numba and, transitively, every package
    module they import (a compiled function freezes the globals it reads, such as
    constants imported from another module).  A module outside that set (the
    command line, the figures, say) cannot change compiled code, so editing it
    recompiles nothing.
    """
    root = Path(__file__).parent
    todo = [p for p in sorted(root.rglob("*.py"))
            if p.name != "_numba_cache.py" and _IMPORTS_NUMBA.search(p.read_text(encoding="utf-8"))]
    keep: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in keep or path.name == "_numba_cache.py":
            continue
        keep.add(path)
        todo.extend(_package_imports(path, root) - keep)
    return sorted(keep)


def source_hash() -> str:
    """Hash of :func:`hashed_modules` (their paths and contents)."""
    root = Path(__file__).parent
    h = hashlib.sha256()
    for path in hashed_modules():
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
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

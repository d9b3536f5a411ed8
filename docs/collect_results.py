"""Copy the committed subset of a `squidflow reproduce --scale full` folder into docs/results/<preset>/.

Usage: python docs/collect_results.py SRC_DIR PRESET

Keeps the index page, every figure (PNG, PDF, GIF), the JSON/CSV summaries, the
sweep table, its sample matrix and manifest (so `squidflow analyze` and
`squidflow figures` can be rerun on the copy); leaves out the per-chunk files
and the large trajectory/field arrays.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

KEEP_SUFFIXES = {".png", ".pdf", ".gif", ".json", ".csv", ".md", ".toml", ".parquet", ".npy"}
SKIP_DIRS = {"chunks"}
MAX_BYTES = 20_000_000


def main(src: str, preset: str) -> None:
    src_dir = Path(src)
    dst = Path(__file__).parent / "results" / preset
    if dst.exists():
        shutil.rmtree(dst)
    for path in sorted(src_dir.rglob("*")):
        rel = path.relative_to(src_dir)
        if not path.is_file() or path.suffix not in KEEP_SUFFIXES or SKIP_DIRS & set(rel.parts):
            continue
        if path.stat().st_size > MAX_BYTES:
            print(f"skipping {rel} ({path.stat().st_size / 1e6:.1f} MB > 20 MB)")
            continue
        (dst / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, dst / rel)
    print(f"copied to {dst}")


if __name__ == "__main__":
    main(*sys.argv[1:])

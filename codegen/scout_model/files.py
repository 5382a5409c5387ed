"""Writing generated files: atomically (temp file + rename), only when the bytes change."""
from __future__ import annotations

import os
from pathlib import Path


def write_atomic(path: Path, text: str) -> bool:
    """Write `text` to `path` unless it already holds exactly that; True when written.

    Unchanged files keep their timestamps, so make does not rebuild the firmware needlessly; a
    crash mid-write leaves the old file, never half a new one.
    """
    path = Path(path)
    data = text.encode()
    if path.exists() and path.read_bytes() == data:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return True

"""Reading the project's TOML files with errors that name the file; writing generated files
atomically (temp file + rename), only when the bytes change."""
from __future__ import annotations

import os
import tomllib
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


def read_toml(path, error=ValueError) -> tuple[dict, bytes]:
    """The TOML file at `path` as a dict, and its bytes (for a digest); `error` (an exception
    class) raised with the path and what is wrong when it cannot be read or is not UTF-8 TOML."""
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise error(f"{path}: cannot read: {e.strerror}") from None
    try:
        return tomllib.loads(raw.decode("utf-8")), raw
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise error(f"{path}: not valid TOML: {e}") from None

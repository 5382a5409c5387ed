"""The Scout MAVLink dialect for the host: the Python module mavgen generated from
firmware/dialect/scout.xml (firmware.mk writes it to build/gen/mavlink/python/scout_mavlink.py,
beside the firmware's C headers), so host and firmware share one description.

`load()` imports it (and registers it with pymavlink as the dialect "scout", so that
`mavutil.mavlink_connection(path, dialect="scout")` and mavlogdump decode our messages).
"""
from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
GENERATED = REPO / "build" / "gen" / "mavlink" / "python" / "scout_mavlink.py"
XML = REPO / "firmware" / "dialect" / "scout.xml"
ENV = "SCOUT_MAVLINK_PY"     # another generated module (e.g. an installed tree)
NAME = "scout"

_mod = None


class DialectError(RuntimeError):
    """The generated dialect module is missing or unusable."""


def path() -> Path:
    return Path(os.environ.get(ENV) or GENERATED)


def load():
    """The generated module (cached). Raises DialectError with the command that makes it."""
    global _mod
    if _mod is not None:
        return _mod
    p = path()
    if not p.exists():
        raise DialectError(f"the MAVLink dialect module {p} is missing: run `make firmware-gen` "
                           "(it generates the firmware's C headers and this module from "
                           f"{XML.relative_to(REPO) if XML.is_relative_to(REPO) else XML})")
    spec = importlib.util.spec_from_file_location("scout_mavlink", p)
    mod = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(mod)
    except Exception as e:       # a broken generated file: say which and how to remake it
        raise DialectError(f"{p}: cannot import the generated dialect ({e}): run "
                           "`make firmware-gen`") from None
    if not hasattr(mod, "MAVLINK_MSG_ID_SCOUT_TELEMETRY"):
        raise DialectError(f"{p} is not the Scout dialect (no SCOUT_TELEMETRY): run `make firmware-gen`")
    _register(mod)
    _mod = mod
    return mod


def stale() -> bool:
    """The XML changed after the module was generated (the firmware may speak another dialect)."""
    p = path()
    return XML.exists() and p.exists() and XML.stat().st_mtime > p.stat().st_mtime


def _register(mod) -> None:
    """Make it importable as pymavlink.dialects.v{10,20}.scout (mavutil.set_dialect looks there)."""
    import pymavlink.dialects.v10 as v10
    import pymavlink.dialects.v20 as v20
    for pkg in (v10, v20):
        sys.modules[f"{pkg.__name__}.{NAME}"] = mod
        setattr(pkg, NAME, mod)


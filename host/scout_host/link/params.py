"""The MAVLink PARAM protocol against the Scout firmware: read one, read all, set and verify.

The firmware answers PARAM_REQUEST_READ and PARAM_SET with PARAM_VALUE (the value now in force:
a refused set leaves the old value, which is how a refusal shows), and PARAM_REQUEST_LIST with
every parameter, index by index. Sets are refused while a run is RUNNING or in HOLD.
"""
from __future__ import annotations

import fnmatch
import math
import struct

from .connection import LinkLost

TIMEOUT_S = 0.5
RETRIES = 4
LIST_FIRST_S = 1.0         # the firmware starts its list within a few ms of the request


class ParamError(RuntimeError):
    """Unknown parameter, refused value."""


def _name(msg) -> str:
    pid = msg.param_id
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.rstrip("\x00")


def _pid(name: str) -> bytes:
    return name.encode("ascii")[:16]


def _ask(link, msg, name: str, timeout: float, retries: int):
    """Send msg until the PARAM_VALUE of `name` answers it (retries counted, RTT kept)."""
    for attempt in range(retries + 1):
        if attempt:
            link.stats.retries += 1
        t0 = link.now()
        link.send(msg)
        v = link.wait_for(lambda x: x.get_type() == "PARAM_VALUE" and _name(x) == name, timeout)
        if v is not None:
            if not attempt:        # Karn's rule: an answer after a resend may be to either copy
                link.stats.rtt.append(link.now() - t0)
            return float(v.param_value)
    raise ParamError(f"parameter {name}: no answer after {retries + 1} tries: no such parameter "
                     "(list them with `scout-host params get`)")


def get(link, name: str, timeout: float = TIMEOUT_S, retries: int = RETRIES) -> float:
    m = link.mavlink
    msg = m.MAVLink_param_request_read_message(link.target.sysid, link.target.compid, _pid(name), -1)
    return _ask(link, msg, name, timeout, retries)


def get_all(link, timeout: float = 3.0) -> dict[str, float]:
    """Every parameter, in the firmware's order (missing indices re-read one by one)."""
    m = link.mavlink
    got, count = {}, None
    request = m.MAVLink_param_request_list_message(link.target.sysid, link.target.compid)
    # the request itself can be lost on a noisy link: asked again while nothing has come
    for attempt in range(RETRIES + 1):
        if attempt:
            link.stats.retries += 1
        link.send(request)
        deadline = link.now() + (timeout if attempt == RETRIES else LIST_FIRST_S)
        while link.now() < deadline and (count is None or len(got) < count):
            for x in link.poll(0.05):
                if x.get_type() == "PARAM_VALUE":
                    count = x.param_count
                    got[x.param_index] = (_name(x), float(x.param_value))
                    deadline = link.now() + timeout
        if count is not None:
            break
    if count is None:
        raise LinkLost(f"no PARAM_VALUE in answer to PARAM_REQUEST_LIST ({RETRIES + 1} tries)")
    for idx in range(count):
        if idx in got:
            continue
        req = m.MAVLink_param_request_read_message(link.target.sysid, link.target.compid, b"", idx)
        for attempt in range(RETRIES + 1):
            link.stats.retries += 1
            link.send(req)
            x = link.wait_for(lambda v: v.get_type() == "PARAM_VALUE" and v.param_index == idx,
                              TIMEOUT_S)
            if x is not None:
                got[idx] = (_name(x), float(x.param_value))
                break
        else:
            raise LinkLost(f"parameter index {idx}: no answer after {RETRIES + 1} tries")
    return dict(got[i] for i in range(count))


def as_float32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def set(link, name: str, value: float, timeout: float = TIMEOUT_S, retries: int = RETRIES) -> float:
    """Set and verify. Raises ParamError when the firmware keeps another value."""
    m = link.mavlink
    value = float(value)
    if not math.isfinite(value):
        raise ParamError(f"{name} = {value}: not a finite number")
    msg = m.MAVLink_param_set_message(link.target.sysid, link.target.compid, _pid(name), value,
                                      m.MAV_PARAM_TYPE_REAL32)
    now = _ask(link, msg, name, timeout, retries)
    if now != as_float32(value):
        raise ParamError(f"the firmware refused {name} = {value:g} and kept {now:g} (out of "
                         "range, inconsistent with the other channel parameters, or a run "
                         f"is in progress){link.auth_hint()}")
    return now


def select(names, patterns) -> list[str]:
    """Names matching any shell-style pattern (case-insensitive), in the firmware's order."""
    if not patterns:
        return list(names)
    out = [n for n in names if any(fnmatch.fnmatch(n.upper(), p.upper()) for p in patterns)]
    return out

"""The registry of study cases: `scout-host study list` prints it in this order (Scout first)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Case:
    name: str
    title: str
    fn: object          # fn(ctx) -> report.CaseResult
    minutes: float      # rough wall time on this 2-core machine
    robots: tuple       # descriptions it loads: compiled once before the pool forks


CASES: dict[str, Case] = {}


def case(name: str, title: str, minutes: float, robots: tuple = ()):
    def deco(fn):
        CASES[name] = Case(name, title, fn, minutes, tuple(robots))
        return fn
    return deco


def load_all() -> dict[str, Case]:
    from . import scout  # noqa: F401, I001  (each registers its cases; Scout first)
    from . import montecarlo  # noqa: F401
    from . import planar  # noqa: F401
    from . import planar_alone  # noqa: F401
    from . import arm7  # noqa: F401
    from . import thesis  # noqa: F401
    return CASES

"""Dynamic load-carrying capacity (DLCC) by bisection over the payload.

Criterion (stated, control.md section 4, scout.md): a payload PASSES when the closed loop runs
to the end without diverging, no commanded input leaves its DC-motor bound at any step
(min margin >= 0: u_min(qd) <= u <= u_max(qd) for every arm and joint), and, when a tolerance
is given, the peak end-effector error stays within it. The DLCC is the largest passing payload.
Assumed: pass/fail is monotone in the payload over the bracket (checked loosely: a pass above a
fail is reported as a warning in the result).

The search brackets [lo, hi] with lo passing and hi failing (hi doubled until it fails), then
shrinks it to `tol`. With k > 1 each round evaluates k payloads at once (k-section: the bracket
shrinks by k + 1 per round), and several searches advance in lockstep, so a sweep of DLCCs
fills a process pool or a cluster: `run_searches(searches, map_fn)` where map_fn(fn, items)
is any parallel map (built-in map by default).
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Outcome:
    """One evaluation: the summary of one closed-loop run at `payload`."""
    payload: float
    passed: bool
    margin: float            # smallest bound margin (N m), negative = outside
    t: float                 # when
    arm: int                 # which arm
    joint: int               # which joint (0-based)
    peak_error_mm: float
    reason: str = ""         # why it failed: "bound", "error", "diverged"
    summary: dict = field(default_factory=dict)


def judge(payload: float, summary: dict | None, error_tol_mm: float | None = None) -> Outcome:
    """Apply the criterion to a run summary (MultiRun.summary(); None = diverged)."""
    if summary is None:
        return Outcome(payload, False, float("-inf"), float("nan"), -1, -1, float("inf"), "diverged")
    err = max(summary["peak_error_mm"])
    m = summary["min_margin"]
    reason = ""
    if m < 0:
        reason = "bound"
    elif error_tol_mm is not None and err > error_tol_mm:
        reason = "error"
    return Outcome(payload, reason == "", m, summary["min_margin_t"], summary["min_margin_arm"],
                   summary["min_margin_joint"], err, reason, summary)


@dataclass
class Search:
    """One DLCC search. task(payload) -> a picklable item that map_fn's fn evaluates to an
    Outcome-able summary; lo must pass (usually 0), hi is a first guess of a failing payload."""
    name: str
    task: object                       # callable payload -> item
    lo: float = 0.0
    hi: float = 1.0
    tol: float = 1e-3
    error_tol_mm: float | None = None
    hi_max: float = 1e4
    history: list = field(default_factory=list)
    best: Outcome | None = None        # the largest passing payload seen
    fail: Outcome | None = None        # the smallest failing payload seen
    warning: str = ""
    _checked_lo: bool = False
    _bracketed: bool = False

    @property
    def done(self) -> bool:
        if not self._checked_lo:
            return False
        if self.best is None:          # even lo fails: nothing to search
            return True
        return self._bracketed and (self.hi - self.lo) <= self.tol

    def points(self, k: int) -> list[float]:
        if not self._checked_lo:
            return [self.lo]
        if not self._bracketed:
            return [self.hi]
        step = (self.hi - self.lo) / (k + 1)
        return [self.lo + step * (i + 1) for i in range(k)]

    def update(self, outs: list[Outcome]) -> None:
        self.history.extend(outs)
        for o in sorted(outs, key=lambda o: o.payload):
            if o.passed and (self.best is None or o.payload > self.best.payload):
                self.best = o
            if not o.passed and (self.fail is None or o.payload < self.fail.payload):
                self.fail = o
        if self.best is not None and self.fail is not None and self.best.payload > self.fail.payload:
            self.warning = (f"non-monotone: {self.best.payload:.4g} kg passes above a failing "
                            f"{self.fail.payload:.4g} kg")
        if not self._checked_lo:
            self._checked_lo = True
            return
        if not self._bracketed:
            if outs[0].passed:
                self.lo = self.hi
                if self.hi * 2 > self.hi_max:
                    raise RuntimeError(f"{self.name}: no failing payload up to {self.hi_max} kg")
                self.hi *= 2
            else:
                self._bracketed = True
            return
        hi = min([self.hi] + [o.payload for o in outs if not o.passed])
        below = [o.payload for o in outs if o.passed and o.payload < hi]
        self.lo, self.hi = max([self.lo] + below), hi

    def _at(self, payload: float) -> Outcome | None:
        return next((o for o in reversed(self.history) if o.payload == payload), None)

    def result(self) -> dict:
        """The DLCC is the bracket's passing end; 'first_fail' its failing end (which actuator
        binds, and when)."""
        b = self._at(self.lo) if self.best is not None else None
        f = self._at(self.hi) if self._bracketed else None
        return {"name": self.name, "dlcc_kg": None if b is None else b.payload,
                "bracket_kg": [self.lo, self.hi], "tol_kg": self.tol, "runs": len(self.history),
                "criterion": "no input outside its DC-motor bound" + (
                    f"; peak error <= {self.error_tol_mm} mm" if self.error_tol_mm else ""),
                "at_dlcc": None if b is None else _where(b),
                "first_fail": None if f is None else dict(_where(f), reason=f.reason),
                "warning": self.warning}


def _where(o: Outcome) -> dict:
    return {"payload_kg": o.payload, "margin_Nm": o.margin, "t_s": o.t, "arm": o.arm,
            "joint": o.joint + 1, "peak_error_mm": o.peak_error_mm}


def run_searches(searches: list[Search], evaluate, map_fn=map, k: int = 1, progress=None) -> list[dict]:
    """Advance every search in lockstep; evaluate(item) -> summary dict or None (diverged).
    Each round submits all searches' points through map_fn at once."""
    rnd = 0
    while not all(s.done for s in searches):
        active = [s for s in searches if not s.done]
        batch = [(s, p) for s in active for p in s.points(k)]
        summaries = list(map_fn(evaluate, [s.task(p) for s, p in batch]))
        for s in active:
            outs = [judge(p, summ, s.error_tol_mm) for (s2, p), summ in zip(batch, summaries) if s2 is s]
            s.update(outs)
        rnd += 1
        if progress is not None:
            progress(rnd, searches)
    return [s.result() for s in searches]

"""The long run: line_traj there and back, over and over, for a chosen span of simulated time
(the goal is one hour; the simulator runs ~1-2x real time, so what fits is a parameter and the
report says what was covered). Checked: the stack high-water mark does not grow after the first
cycle, every cycle reaches DONE (no stuck state machine), no telemetry gap above TEL_GAP_BOUND_S,
the firmware's heartbeat never misses a second, no reset, no overrun.

Stack: the high-water mark is the deepest the stack ever was since boot; it deepens whenever an
interrupt first lands deeper in the main loop's calls than before, by up to the deepest an
interrupt handler goes (measured: 3498 -> 3484 B free at 50 ms, 3696 -> 3678 B at 200 Hz, at
random times). A leak or a recursion would deepen it again and again: the check is that, after
the first cycle, it deepened in all by at most the handlers' worst depth, computed from the
ELF's call tree (isr_stack.py; 35 B for the 200 Hz psa1g40q build). `stack_lows` lists every new
low with its time.
"""
from __future__ import annotations

from scout_host.link import Link, Recorder
from .isr_stack import isr_stack_depth

TEL_GAP_BOUND_S = 0.25        # telemetry every 50 ms; 5 periods without one is a failure
HB_GAP_BOUND_S = 1.2          # the firmware's HEARTBEAT is due every second


def run_long(sim_seconds: float = 3600.0, *, seed: int = 7, elf=None) -> dict:
    import scout_hil
    from scout_hil.api import DEFAULT_ELF
    from scout_bench.experiment import robot_of, start_pose
    from .soak import Soak
    run = scout_hil.start(elf, uart="stream", q0=start_pose(robot_of()), seed=seed)
    try:
        link = Link(run.stream, nonce=0)
        log = Recorder(link)
        link.connect(5.0)
        rep = Soak(link, log, run.sim, trim=True).run(sim_seconds=sim_seconds,
                                                     first_id=1).as_dict()
    finally:
        run.stop()
    sf = rep["stack_free"]
    rep.update({"sim_seconds_asked": sim_seconds, "tel_gap_bound_s": TEL_GAP_BOUND_S,
                "hb_gap_bound_s": HB_GAP_BOUND_S,
                "stack_jitter_b": isr_stack_depth(str(elf or DEFAULT_ELF))["worst_b"],
                "stack_growth_after_first_cycle": (sf[0] - min(sf)) if sf else None})
    rep["stack_free"] = sorted(set(sf))          # the values seen (one per cycle is long)
    return rep


def verdict(rep: dict) -> list[str]:
    """What went wrong in a long run (empty: nothing)."""
    bad = []
    if rep["stuck"] or rep["uploads_failed"]:
        bad.append(f"stuck or failed cycles: {rep['stuck'] + rep['uploads_failed']}")
    growth = rep["stack_growth_after_first_cycle"] or 0
    if growth > rep["stack_jitter_b"]:
        bad.append(f"stack high-water grew {growth} B after the first cycle (new lows "
                   f"{rep['stack_lows']})")
    if rep["tel_gap_max_s"] > TEL_GAP_BOUND_S:
        bad.append(f"telemetry gap {rep['tel_gap_max_s']} s > {TEL_GAP_BOUND_S} s")
    if rep["hb_gap_max_s"] > HB_GAP_BOUND_S:
        bad.append(f"heartbeat gap {rep['hb_gap_max_s']} s > {HB_GAP_BOUND_S} s")
    if rep["resets_bridge"] or rep["counters"]["overruns"]:
        bad.append(f"resets {rep['resets_bridge']}, overruns {rep['counters']['overruns']}")
    return bad

"""The real firmware (firmware/, built by `make firmware`) on the simulated robot: the study's
line_traj run through the pty and in stream mode, overload, link loss, watchdog resets,
byte-for-byte repeatability. The long studies (capacities, sensitivities, laws) are in
`python -m scout_bench.hil` (pytest -m bench: test_hil_bench.py)."""

import numpy as np
import pytest

from scout_bench.experiment import DURATION, STUDY_PEAK, line_traj, run_line
from scout_host.link import dialect

M = dialect.load()
RUNNING, HOLD, DONE = M.SCOUT_STATE_RUNNING, M.SCOUT_STATE_HOLD, M.SCOUT_STATE_DONE

HB_TIMEOUT_S = 0.5            # firmware default HB_TIMEOUT_MS
PERIOD_S = 0.05               # firmware default CTRL_PERIOD_MS
UPDATE_MAX_S = 0.03           # one psa1 control update (firmware/README.md: ~27 ms)
FINAL_TOL = {"one": 0.015, "both": 0.010}   # m: the end effector ends at the target within this
EDGE_US = 0.5                 # two pin edges, each seen up to ~4 cycles late by simavr

_RUNS = {}


@pytest.fixture(scope="module")
def runs(scout_elf, bridge_exe):
    """Runs shared by the tests of this module (each one is seconds of simulation)."""
    def get(name, **kw):
        if name not in _RUNS:
            _RUNS[name] = run_line(scout_elf, bridge=bridge_exe, **kw)
        return _RUNS[name]
    return get


def check_line_run(r, case):
    """Telemetry covers the whole motion, the firmware reports what it did, the arms end there."""
    tel = r.tel
    st = tel["state"]
    assert r.done, "the trajectory never reached DONE"
    run = (st == RUNNING) | (st == DONE)
    tt = tel["traj_time_ms"][run]
    # the update at START itself is not reported (telemetry is rate-limited to one per period)
    assert tt[0] <= 2 * PERIOD_S * 1000 and tt.max() >= DURATION * 1000
    assert np.max(np.diff(tel["time_boot_ms"][run])) <= PERIOD_S * 1000 + 1   # no update missing
    assert r.cycles_max < PERIOD_S * 16e6
    if r.uart_out:   # stream mode; over the pty one overrun was seen once in ~10 runs (reported)
        assert r.overruns == 0
    assert r.final_err < FINAL_TOL[case] and r.final_err_meas < FINAL_TOL[case]
    # the measured errors are what the firmware's own potentiometer angles give, near the truth
    assert abs(r.peak_err_meas - r.peak_err_true) < 0.006
    target = line_traj().position(np.array([DURATION]))[0]
    print(f"\n{case} arm(s), {r.payload} kg: peak end-effector error {1e3 * r.peak_err_meas:.1f} mm "
          f"measured (telemetry) / {1e3 * r.peak_err_true:.1f} mm true (plant), study "
          f"{1e3 * STUDY_PEAK[case]:.0f} mm; final {1e3 * r.final_err:.1f} mm from {target}; "
          f"servo on its motor line {100 * r.sat_fraction:.0f} % of the motion")


def test_line_one_arm_through_pty(runs):
    """Left arm alone, 0.09 kg, the study's setup; the host on the pty, on simulated time."""
    r = runs("one-pty", case="one", payload=0.09, uart="pty", clock="sim")
    check_line_run(r, "one")
    assert r.peak_err_true < 0.04


def test_line_both_arms_through_pty_wall_clock(runs):
    """Both arms holding 0.3 kg; a host on the wall clock, the simulator paced to real time."""
    r = runs("both-pty", case="both", payload=0.3, uart="pty", clock="wall", settle=0.8)
    check_line_run(r, "both")
    assert r.peak_err_true < 0.04
    # the closed chain: the grasp carries the weight, its springs barely stretch
    assert r.load_share and abs(sum(r.load_share) - 1) < 1e-6 and min(r.load_share) > 0.3
    assert r.grasp_drift_max < 1e-3
    print(f"grasp: |F| max {r.grasp_force_max:.2f} N, internal (squeeze) max "
          f"{r.grasp_internal_max:.2f} N, drift max {1e6 * r.grasp_drift_max:.0f} um, "
          f"vertical load share {r.load_share}")


def test_overload_stalls_and_deflects(runs):
    """0.4 kg on the left arm: its elbow servo stalls at its torque limit and the arm drops."""
    ok = runs("one-stream", case="one", payload=0.09)
    r = runs("one-heavy", case="one", payload=0.4, settle=0.7)
    assert not r.ok
    assert "L3" in r.stalled
    assert r.sat_fraction > 0.9
    assert r.final_err > 0.1 > 3 * ok.final_err
    z_drop = r.rec["q"][-1][2] - ok.rec["q"][-1][2]
    assert abs(z_drop) > 0.2                 # rad: the elbow gave way


def test_stiffness_mapping_removes_sag(runs):
    """ACT_MODE 1 pre-loads each servo by u / K_SERVO: the static sag at the end shrinks."""
    speed = runs("one-stream", case="one", payload=0.09)
    stiff = runs("one-stiff", case="one", payload=0.09, act_mode="stiffness")
    assert stiff.done and stiff.final_err < speed.final_err
    print(f"\nfinal error at 0.09 kg: speed mapping {1e3 * speed.final_err:.1f} mm, stiffness "
          f"mapping {1e3 * stiff.final_err:.1f} mm; peak {1e3 * speed.peak_err_true:.1f} / "
          f"{1e3 * stiff.peak_err_true:.1f} mm")


def test_link_loss_holds_within_timeout(runs):
    """The host stops its heartbeats 1 s into the motion: the firmware holds within
    HB_TIMEOUT_MS (plus at most the control update in progress), freezes every pulse, says so."""
    r = runs("link-loss", case="both", payload=0.3, stop_heartbeats_at=1.0, settle=0.5)
    log = r.log
    t_stop = r.events["heartbeats_stopped"]
    last_hb = max(t for t in log.hb_sent if t <= t_stop)
    held = [t for t, hb in log.heartbeats if hb.custom_mode == HOLD]
    text = [t for t, s in log.statustext if "heartbeat lost" in s]
    assert held and text
    t_hold = text[0]
    assert last_hb + HB_TIMEOUT_S <= t_hold <= last_hb + HB_TIMEOUT_S + UPDATE_MAX_S + 0.005
    tel = r.tel
    h = tel["state"] == HOLD
    assert h.any() and np.all(tel["flags"][h].astype(int) & 16)          # HOLD_LINK
    assert np.all(tel["traj_time_ms"][h] == tel["traj_time_ms"][h][0])  # trajectory clock paused
    assert np.all(tel["pulse_us"][h] == tel["pulse_target_us"][h])      # no ramp left
    # the servos see one constant pulse from one frame after the hold on; the arm settles
    rec = r.rec
    after = rec["t"] > t_hold + 0.021
    P = rec["pulse_us"][after]
    assert np.max(np.abs(P - P[0])) <= EDGE_US                             # us (edge jitter)
    # the arms, stopped while moving, ring on the servos' lightly damped loops (the 0.3 kg object
    # on their stiffness, ~5 Hz) and settle where the frozen pulses hold them within ~0.6 s
    q = rec["q"][after]
    late = rec["t"][after] > t_hold + 0.6
    from scout_bench.experiment import _ee_many, robot_of
    E = _ee_many(robot_of(), 0, q[late][:, :3])
    creep = np.max(np.linalg.norm(E - E[0], axis=1))
    assert creep < 0.002
    assert np.max(np.abs(rec["qd"][-100:])) < 0.05
    print(f"\nheartbeats stopped at {t_stop:.3f} s (last one {last_hb:.3f} s): HOLD at "
          f"{t_hold:.3f} s = last heartbeat + {1e3 * (t_hold - last_hb):.0f} ms; end effector "
          f"moves {1e3 * creep:.1f} mm from 0.6 s after the hold on")


def pulses_around(r, t_reset):
    """Last complete pulse before the reset and first after, per servo (us), and the
    longest time a servo went without a pulse."""
    rec = r.rec
    t, P, A = rec["t"], rec["pulse_us"], rec["attached"]
    k = np.searchsorted(t, t_reset)
    before = P[k - 1]
    changed = np.flatnonzero(np.any(np.abs(P[k:] - before) > 0.5, axis=1))
    detached = np.flatnonzero(~A[k:].all(axis=1))
    return before, P[k:], detached, changed


class PulseLog:
    """Every complete pulse per servo, (rising-edge cycle, width in cycles), from the replies."""

    def __init__(self):
        self.pulses = [[] for _ in range(6)]

    def __call__(self, sim, r):
        for c, s in enumerate(r.servos):
            if s.n_new:
                self.pulses[c].append((s.last_rise, s.width_cycles))

    def intervals_us(self, c):
        rise = np.array([p[0] for p in self.pulses[c]], dtype=float)
        return rise[1:] / 16.0, np.diff(rise) / 16.0     # (rise of the later pulse, interval)


def test_watchdog_reset_mid_motion_no_jump(runs):
    """A watchdog reset 1.5 s into the motion, between two pulses: the firmware comes back with
    the very pulses it was sending (warm resume, flag WARM_RESUME), no runt pulse, no missing
    frame (the resumed outputs are connected before the servo timers start, so the first pulse
    follows within one frame), the run ends (the arms stay at the last targets)."""
    log = PulseLog()
    r = runs("wdt", case="both", payload=0.3, reset_at=1.5, reset_phase_us=5000, settle=0.5,
             on_reply=log)
    (cycle, kind, mcusr), = r.events["resets"]
    assert kind == 1 and mcusr & 0x08
    t_reset = cycle / 16e6
    after = [s for s in r.log.statuses if s.reset_cause & 0x08]
    assert after and after[-1].flags & 512 and after[-1].state == 2     # WARM_RESUME, IDLE
    before, P_after, detached, changed = pulses_around(r, t_reset)
    # no pulse cut, and every pulse after the reset has the width of the last one before it
    assert np.max(np.abs(P_after - before)) <= EDGE_US
    assert len(detached) == 0          # never 30 ms (the servo's attach window) without a pulse
    # pulse to pulse: every 20 ms frame, and across the reset no longer than one frame
    # (5 ms into the frame + the boot up to servo_pwm_start)
    worst = 0.0
    for c in range(6):
        at, iv = log.intervals_us(c)
        across = np.flatnonzero(at > 1e6 * t_reset)[0]       # first pulse after the reset
        steady = np.ones(len(iv), dtype=bool)
        steady[across] = False
        assert np.all(np.abs(iv[steady] - 20000.0) <= EDGE_US)
        worst = max(worst, iv[across])
        assert iv[across] <= 20000.0
    print(f"\nwatchdog reset at {t_reset:.4f} s: pulses continue at the same widths; the pulse "
          f"before the reset and the first after it {worst / 1e3:.2f} ms apart (frame 20 ms)")


def test_reset_during_pulse_gives_one_runt(runs):
    """A reset while the pulses are high (1 ms into the frame) cuts them: the servos see one
    runt pulse (what the hardware does: every pin floats at reset); the firmware itself still
    resumes at the pre-reset widths. Reported, not a firmware fault."""
    r = runs("wdt-runt", case="both", payload=0.3, reset_at=1.5, reset_phase_us=1000, settle=0.3)
    (cycle, kind, _), = r.events["resets"]
    t_reset = cycle / 16e6
    before, P_after, detached, changed = pulses_around(r, t_reset)
    runt = P_after[0]
    cut = np.abs(runt - before) > 0.5
    assert cut.any() and np.all(np.abs(runt[cut] - 1000.0) < 1.0)        # cut 1000 us into them
    k = np.searchsorted(r.rec["t"], t_reset)
    last = P_after[-1]
    # then the width of the frame the reset cut (its ramp step): within one frame-to-frame step
    # of the ramp just before the reset from the last complete pulse
    P = r.rec["pulse_us"]
    step = np.max(np.abs(np.diff(P[k - 200:k], axis=0)), axis=0)
    assert np.all(np.abs(last - before) <= step + EDGE_US)
    q = r.rec["q"]
    lurch = np.max(np.abs(q[k:k + 80] - q[k]), axis=0)
    print(f"\nreset during the pulses: one runt pulse of {runt.round(1)} us; the joints move up to "
          f"{lurch.round(3)} rad in the next 80 ms")


def test_reboot_in_hold_real_watchdog(runs):
    """HOLD 1 s into the motion, then REBOOT: the firmware's own watchdog resets it 50 ms later;
    the pulses before and after are the same."""
    state = {}

    def script(link, now):
        if now >= 1.0 and "hold" not in state:
            state["hold"] = link.command(M.SCOUT_CMD_HOLD)
        elif "hold" in state and now >= 1.2 and "reboot" not in state:
            state["reboot"] = link.command(M.SCOUT_CMD_REBOOT)

    r = runs("reboot", case="both", payload=0.3, after_start=script, settle=0.0)
    assert state["hold"].result == 0 and state["reboot"].result == 0
    (cycle, kind, mcusr), = r.events["resets"]
    assert kind == 1 and mcusr & 0x08                # a real watchdog time-out
    before, P_after, detached, changed = pulses_around(r, cycle / 16e6)
    assert np.max(np.abs(P_after - before)) <= EDGE_US


def test_identical_runs_byte_for_byte(scout_elf, bridge_exe, runs):
    """Stream mode: two runs with the same inputs give the same telemetry and the same bytes on
    the wire both ways; another noise seed gives other telemetry."""
    a = runs("one-stream", case="one", payload=0.09)
    b = run_line(scout_elf, bridge=bridge_exe, case="one", payload=0.09)
    assert len(a.telemetry_bytes) > 60 * 106
    assert a.telemetry_bytes == b.telemetry_bytes
    assert a.uart_out == b.uart_out and a.uart_in == b.uart_in
    assert np.array_equal(a.rec["q"], b.rec["q"])
    c = run_line(scout_elf, bridge=bridge_exe, case="one", payload=0.09, seed=2, settle=0.0)
    n = min(len(c.telemetry_bytes), len(a.telemetry_bytes))
    assert c.telemetry_bytes[:n] != a.telemetry_bytes[:n]

"""Smoke test of the real firmware ELF on a simulated ATmega2560 (simavr): HEARTBEAT on UART0,
servo pulse widths at boot and for a commanded pose, cycle markers."""
import math

from fwtest import NCH, START_POSE, measured_angle, parse, run_sim, ticks

START = 1

def test_boot_heartbeat_and_pulses(harness, mav):
    mv, uart, pulses, marks = run_sim(harness, 2100, START_POSE)
    msgs = parse(mav, uart)
    kinds = [m.get_type() for m in msgs]
    assert "BAD_DATA" not in kinds
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert len(hb) == 3  # t = 0 (boot), 1 s, 2 s
    assert hb[-1].custom_mode == 2 and hb[-1].get_srcSystem() == 1 and hb[-1].mavlink_version == 3
    st = [m for m in msgs if m.get_type() == "SCOUT_STATUS"][-1]
    assert st.ram_static <= 4096 and 0 < st.stack_free < 8192 - st.ram_static
    assert st.reset_cause & 1  # power-on
    for c in range(NCH):
        widths = [w for _, w in pulses[c]]
        assert len(widths) >= 90  # 50 Hz from the first frame on
        expect = ticks(c, measured_angle(c, mv[c]))
        assert all(abs(w / 8 - expect) <= 0.75 for w in widths), (c, expect, set(widths))
        rises = [r for r, _ in pulses[c]]
        periods = {b - a for a, b in zip(rises, rises[1:])}
        assert all(abs(p - 320000) <= 8 for p in periods)  # 20 ms frames, no runt pulses
    assert len(marks[0]) >= 38  # a control update every 50 ms (measure only while idle)


def test_commanded_pose(harness, mav):
    """Upload start pose -> target pose and START: the pulses ramp to the target's widths."""
    host = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    target = [START_POSE[0] + 0.15, START_POSE[1] + 0.1, START_POSE[2] - 0.2,
              START_POSE[3] - 0.15, START_POSE[4] + 0.1, START_POSE[5] - 0.2]
    items = [(0, START_POSE), (400, target)]
    sched = [(t, mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(host))
             for t in range(50, 4000, 200)]
    sched.append((100, mav.MAVLink_scout_traj_count_message(1, 1, 11, 2, 0.0).pack(host)))
    for k, (t, q) in enumerate(items):
        wire = [round(x * 1e4) for x in q]
        sched.append((150 + 50 * k, mav.MAVLink_scout_traj_item_message(
            1, 1, 11, k, t, wire, [0] * 6).pack(host)))
    sched.append((400, mav.MAVLink_scout_command_message(1, 1, START, 1, 11).pack(host)))
    mv, uart, pulses, marks = run_sim(harness, 3000, START_POSE, sched)
    msgs = parse(mav, uart)
    acks = [m for m in msgs if m.get_type() == "SCOUT_TRAJ_ACK"]
    assert acks and acks[0].result == 0 and acks[0].seq == 2
    cmd = [m for m in msgs if m.get_type() == "SCOUT_COMMAND_ACK"]
    assert cmd and cmd[0].result == 0 and cmd[0].state == 3
    for c in range(NCH):
        widths = [w / 8 for _, w in pulses[c]]
        start, goal = ticks(c, measured_angle(c, mv[c])), ticks(c, round(target[c] * 1e4) * 1e-4)
        assert abs(widths[-1] - goal) <= 0.75, (c, widths[-1], goal)
        # the ramp moves monotonically from start to goal, never beyond (no runt, no overshoot)
        lo, hi = min(start, goal) - 0.75, max(start, goal) + 0.75
        assert all(lo <= w <= hi for w in widths)
        steps = [b - a for a, b in zip(widths, widths[1:])]
        # simavr reports pin edges up to 5 cycles late: +-0.625 tick per edge
        assert all(s * math.copysign(1, goal - start) >= -1.25 for s in steps)
    tm = [m for m in msgs if m.get_type() == "SCOUT_TELEMETRY" and m.state in (3, 5)]
    assert tm and max(m.cycles for m in tm) > 0
    law = [w for r, w in marks[1]]
    assert law, "PA1 marker never seen"
    update = [w for r, w in marks[0]]
    print(f"\nsimavr: control update {max(update)} cycles max, law (both arms) "
          f"{max(law)} cycles max = {max(law) / 16000:.2f} ms")
    # the firmware's own cycle count agrees with the marker pin of the same update
    widths = sorted(w for _, w in marks[0])
    for m in tm:
        assert min(abs(w - m.cycles) for w in widths) < 200, m.cycles
    st = [m for m in msgs if m.get_type() == "SCOUT_STATUS"]
    assert st[-1].overruns == 0


def test_watchdog_reboot_resumes_without_jump(harness, mav):
    """REBOOT: a real watchdog reset in the simulator; the servos resume their exact pulses, no
    pulse is cut or stretched, and the firmware reports a warm resume."""
    host = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    sched = [(500, mav.MAVLink_scout_command_message(1, 1, 9, 1, 0).pack(host))]
    mv, uart, pulses, _ = run_sim(harness, 2500, START_POSE, sched)
    msgs = parse(mav, uart)
    ack = [m for m in msgs if m.get_type() == "SCOUT_COMMAND_ACK"]
    assert ack and ack[0].result == 0
    st = [m for m in msgs if m.get_type() == "SCOUT_STATUS"]
    assert st[0].reset_cause & 1 and st[-1].reset_cause == 8 and st[-1].flags & 512
    for c in range(NCH):
        widths = [w / 8 for _, w in pulses[c]]
        assert max(widths) - min(widths) <= 1.25, (c, min(widths), max(widths))
        rises = [r / 16000 for r, _ in pulses[c]]
        gaps = [b - a for a, b in zip(rises, rises[1:]) if abs(b - a - 20) > 0.01]
        assert len(gaps) == 1 and gaps[0] < 100  # a few frames without pulses during the reset

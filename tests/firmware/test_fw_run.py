"""The firmware's commands and runs on the host (the real logic, a stub HAL below): START to
DONE, the speed and stiffness mappings, holds, soft limits, refusals, REBOOT."""
import ctypes

import pytest

from fwtest import (DETACH, HOLD, NCH, PARAM_RESET, REBOOT, RESUME, START, START_POSE, STOP,
                    ST_DETACHED, ST_DONE, ST_HOLD, ST_IDLE, ST_RUNNING, line_items, ticks_of,
                    upload_ok)


def run_to_state(fw, state, limit_ms=10000):
    for _ in range(limit_ms):
        if fw.lib.app_state() == state:
            return
        fw.step(1, heartbeat_every=200)
    raise AssertionError(f"state {state} not reached, now {fw.lib.app_state()}")


def test_start_run_done_and_acks(fw):
    ack = fw.command(START, nonce=1, traj_id=1)
    assert ack.result == 2  # no trajectory
    items = line_items()
    upload_ok(fw, items, traj_id=1)
    assert fw.command(START, nonce=2, traj_id=1).result == 5  # no host heartbeat yet
    fw.heartbeat()
    assert fw.command(START, nonce=3, traj_id=9).result == 3  # wrong trajectory id
    ack = fw.command(START, nonce=4, traj_id=1)
    assert (ack.result, ack.state) == (0, ST_RUNNING)
    again = fw.command(START, nonce=4, traj_id=1)  # a retry: same answer, not "already running"
    assert (again.result, again.state) == (0, ST_RUNNING)
    assert fw.command(START, nonce=5, traj_id=1).result == 1
    run_to_state(fw, ST_DONE)
    assert 3000 <= fw.now <= 3400
    tm = fw.take("SCOUT_TELEMETRY")
    assert tm and all(1 <= s <= 255 for t in tm for s in t.speed)
    assert fw.command(STOP, nonce=6).state == ST_IDLE


def test_speed_command_follows_the_map(fw):
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.take()
    fw.step(500, heartbeat_every=200)
    tm = [t for t in fw.take("SCOUT_TELEMETRY") if t.state == ST_RUNNING]
    assert tm
    limits = [550, 960, 960] * 2
    for t in tm:
        for c in range(NCH):
            assert t.speed[c] == max(1, min(255, abs(t.u[c]) * 254 // limits[c] + 1))


def test_heartbeat_loss_holds(fw):
    upload_ok(fw, line_items(20, 3000), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(400, heartbeat_every=200)
    assert fw.lib.app_state() == ST_RUNNING
    t_last = fw.now
    fw.take()
    for _ in range(1000):  # host goes silent
        fw.step(1)
        if fw.lib.app_state() == ST_HOLD:
            break
    assert fw.lib.app_state() == ST_HOLD
    assert 500 < fw.now - (t_last - t_last % 200) <= 560
    text = fw.take("STATUSTEXT")
    assert text and "heartbeat" in text[0].text
    cur = list(fw.arr("stub_servo_cur", ctypes.c_uint16, NCH))
    fw.step(200)  # frozen: pulses do not move
    assert list(fw.arr("stub_servo_cur", ctypes.c_uint16, NCH)) == cur
    st = fw.wait_for("SCOUT_STATUS")
    assert st.link_losses == 1 and st.flags & 16
    assert fw.command(RESUME, nonce=2).result == 5  # link still down
    fw.heartbeat()
    ack = fw.command(RESUME, nonce=3)
    assert (ack.result, ack.state) == (0, ST_RUNNING)


def test_hold_resume_and_detach_rules(fw):
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(100, heartbeat_every=100)
    assert fw.command(DETACH, nonce=2).result == 1  # not while running
    assert fw.command(HOLD, nonce=3).state == ST_HOLD
    assert fw.command(PARAM_RESET, nonce=4).result == 1
    assert fw.command(RESUME, nonce=5).state == ST_RUNNING
    assert fw.command(STOP, nonce=6).state == ST_IDLE
    assert fw.command(DETACH, nonce=7).state == ST_DETACHED
    assert fw.var("stub_servo_want", ctypes.c_uint8).value == 0
    assert fw.command(99, nonce=8).result == 4


def test_soft_limits_clamp_commands(fw):
    # a target inside the limits, then the limit moved inside it: every command is clamped
    upload_ok(fw, line_items(), traj_id=1)
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"L3_Q_MAX", 2.0, 9))
    assert fw.take("PARAM_VALUE")[0].param_value == pytest.approx(2.0)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(200, heartbeat_every=100)
    tgt = fw.arr("stub_servo_target", ctypes.c_uint16, NCH)
    assert tgt[2] <= ticks_of(2, 2.0)
    tm = fw.take("SCOUT_TELEMETRY")[-1]
    assert tm.flags & 32


def test_stiffness_mapping_offsets_target(fw):
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"ACT_MODE", 1.0, 9))
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"WP_HANDOFF", 2.0, 9))
    upload_ok(fw, line_items(), traj_id=1)
    fw.heartbeat()
    fw.command(START, nonce=1, traj_id=1)
    fw.step(300, heartbeat_every=100)
    t = [m for m in fw.take("SCOUT_TELEMETRY") if m.state == ST_RUNNING][-1]
    k = [7.8781697, 14.209353, 14.209353] * 2
    # The pre-load is the law's torque at zero error, u_add(x_des) = g(q_des) + Coulomb(qd_des),
    # not its feedback (PROTOCOL.md): gravity from the model; the Coulomb part (<= 0.01 N m, its
    # sign unknown here: telemetry has no qd_des) is within the 3-tick tolerance.
    from scout_model import load_robot
    robot = load_robot("scout3")
    for a in range(2):
        q_des = [t.q_des[3 * a + j] * 1e-4 for j in range(3)]
        g = robot.g(q_des)
        for j in range(3):
            c = 3 * a + j
            expect = ticks_of(c, min(max(q_des[j] + g[j] / k[c], [-1.5708, -3.1416, 0.0][j]),
                                     [1.5708, 0.0, 3.1416][j]))
            assert abs(t.pulse_target[c] - expect) <= 3


def test_start_refused_far_from_first_waypoint(fw):
    far = list(START_POSE)
    far[2] += 0.5
    items = line_items(start=far)
    upload_ok(fw, items, traj_id=1)
    fw.heartbeat()
    assert fw.command(START, nonce=1, traj_id=1).result == 7
    fw.send(fw.m.MAVLink_param_set_message(1, 1, b"START_TOL_RAD", 0.0, 9))
    assert fw.command(START, nonce=2, traj_id=1).result == 0


def test_reboot_command(fw):
    assert fw.command(REBOOT, nonce=1).result == 0
    fw.step(100)
    assert fw.var("stub_reboots", ctypes.c_uint32).value >= 1

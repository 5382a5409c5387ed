"""scout-host jog's loop on the simulated robot (the product firmware, 200 Hz), keys from a
script: the setpoints it streams, checked against independent references (refmodel's D-H
forward kinematics of the joint angles sent, the steps the script asked for, the plant's own
arm pose), the refusal at the workspace's edge, and the deadman: the firmware holds the last
setpoint when setpoints stop, and holds (HOLD) when the host goes silent."""
import numpy as np
import pytest
import refmodel

from scout_bench.jog_latency import run_jog

STEP = 0.002
PHASE1 = [(0.3 + 0.1 * k, "x+") for k in range(5)]           # +10 mm in x
PHASE2 = [(1.2 + 0.1 * k, "z+") for k in range(3)]           # +6 mm in z
HELD = [(2.0, "coarser"), (2.01, "coarser")] + \
       [(2.1 + 0.03 * k, "x-") for k in range(50)]           # 8 mm steps, auto-repeat, 1.5 s
SCRIPT = PHASE1 + PHASE2 + HELD


def ee(robot, a, q):
    return refmodel.fk(robot.spec, q)[:3, 3] + np.asarray(robot.arms[a].base)


@pytest.fixture(scope="module")
def res(elf_200hz, bridge_exe):
    return run_jog(SCRIPT, elf_200hz, arms="both", step_mm=2.0, speed_mm_s=100.0, tail_s=1.0,
                   bridge=bridge_exe, link_loss_s=2.5)


def sent_until(res, t_rel):
    return [p for now, p in res["sent"] if now < res["t_keys"] + t_rel]


def q_of(point):
    return np.asarray(point[1], dtype=float).reshape(2, 3) * 1e-4


def test_the_sent_joint_angles_reach_the_cartesian_targets_the_keys_asked_for(res):
    robot = res["robot"]
    p0 = np.array([ee(robot, a, res["q_start"][a]) for a in range(2)])
    after1 = q_of(sent_until(res, 1.1)[-1])
    after2 = q_of(sent_until(res, 2.0)[-1])
    for a in range(2):                        # 1e-4 rad counts: ~0.03 mm at 0.31 m
        np.testing.assert_allclose(ee(robot, a, after1[a]), p0[a] + [5 * STEP, 0, 0], atol=1e-4)
        np.testing.assert_allclose(ee(robot, a, after2[a]), p0[a] + [5 * STEP, 0, 3 * STEP],
                                   atol=1e-4)
    held = [q_of(p) for now, p in res["sent"] if now >= res["t_keys"] + 2.1]
    xs = [ee(robot, 0, q[0])[0] for q in held]
    assert len(held) > 3 and np.all(np.diff(xs) < 0)          # only ever back, in x
    for q in held:                                             # y and z stay put
        for a in range(2):
            np.testing.assert_allclose(ee(robot, a, q[a])[1:], (p0[a] + [0, 0, 3 * STEP])[1:],
                                       atol=1e-4)
    assert res["summary"]["taken"] == len(res["sent"]) + 1     # the firmware took every one


def test_a_key_held_past_the_edge_is_refused_naming_the_limit_and_nothing_unsafe_is_sent(res):
    robot = res["robot"]
    refused = [s for s in res["said"] if s.startswith("refused")]
    assert refused and "joint L2 (shoulder_pitch)" in refused[0] and "L2_Q_MIN" in refused[0]
    assert len(refused) < len(res["refusals"])                 # repeats are not re-printed
    lo = np.array([j.limits[0] for j in robot.joints])
    hi = np.array([j.limits[1] for j in robot.joints])
    for _, p in res["sent"]:
        q = q_of(p)
        assert np.all(q >= lo - 1e-4) and np.all(q <= hi + 1e-4)
    m = res["m"]
    assert not any(t.flags & m.SCOUT_FLAG_CLAMPED for t in res["telemetry"])
    # after the first refusal, nothing more was sent (the key stayed held against the edge)
    t_ref = res["refusals"][0][0]
    assert all(now <= t_ref for now, _ in res["sent"])


def test_when_setpoints_stop_the_firmware_holds_the_last_one(res):
    m = res["m"]
    robot = res["robot"]
    last = q_of(res["sent"][-1][1])
    t_end = res["t_keys"] + SCRIPT[-1][0] + 1.0
    tail = [t for t in res["telemetry"] if t.state == m.SCOUT_STATE_RUNNING][-5:]
    assert len(tail) == 5
    assert all(t.flags & m.SCOUT_FLAG_STREAM_DRY for t in tail)    # dry, still RUNNING
    assert res["summary"]["idle_holds"] >= 2
    # the servo pulses stopped changing, and the arms rest at the last setpoint
    late = [t for t, c in res["changes"] if t > t_end - 0.4 and t <= t_end]
    assert late == []
    q_plant = res["sim_q"][np.searchsorted(res["sim_t"], t_end) - 1].reshape(2, 3)
    for a in range(2):
        err = np.linalg.norm(ee(robot, a, q_plant[a]) - ee(robot, a, last[a]))
        assert err < 0.01, (a, err)


def test_when_the_host_goes_silent_the_firmware_holds(res):
    m = res["m"]
    tel = res["after_loss"]
    assert tel and tel[-1].state == m.SCOUT_STATE_HOLD and tel[-1].flags & m.SCOUT_FLAG_HOLD_LINK
    assert res["changes_after_loss"] == []
    assert res["pulses_after_loss"] == res["pulses_before_silence"]


def test_a_signed_jog_streams_its_setpoints(elf_200hz, bridge_exe):
    script = [(0.2, "x+"), (0.3, "x+"), (0.6, "z-")]
    r = run_jog(script, elf_200hz, arms="left", bridge=bridge_exe, tail_s=0.5, record=False,
                sign_key=bytes(range(32)))
    assert len(r["sent"]) == 3 and r["summary"]["taken"] == 4
    assert r["refusals"] == [] and r["summary"]["resends"] == 0
    robot = r["robot"]
    want = ee(robot, 0, r["q_start"][0]) + [2 * STEP, 0, -STEP]
    np.testing.assert_allclose(ee(robot, 0, q_of(r["sent"][-1][1])[0]), want, atol=1e-4)
    # the right arm was not jogged: its channels are the measured pose in every point
    for _, p in r["sent"]:
        np.testing.assert_allclose(q_of(p)[1], r["q_start"][1], atol=1e-4)

"""Planning and validation against independent references: the reference D-H model
(tests/model/refmodel.py), the study's stated joints, the object's weight, the protocol's CRC
recipe."""
import struct

import numpy as np
import pytest

import refmodel as ref
from scout_model.trajectory import TrajectoryError, load_trajectory
from scout_host.plan import PlanError, encode, joint_move, make_plan

Q_L0 = np.array([-0.6747, -2.4951, 2.3529])     # scout.md
Q_R0 = np.array([0.6747, -2.4951, 2.3529])


def ref_jacobian(spec, q, h=1e-6):
    return np.column_stack([(ref.fk(spec, q + h * e)[:3, 3] - ref.fk(spec, q - h * e)[:3, 3]) / (2 * h)
                            for e in np.eye(len(q))])


@pytest.mark.parametrize("name", ["line_traj", "circle", "min_jerk"])
def test_waypoints_reach_the_trajectory_points(scout3, name):
    tr = load_trajectory(name)
    plan = make_plan(scout3, tr, arms="both")
    assert plan.count == 20
    np.testing.assert_allclose(plan.times, np.linspace(0, tr.duration, 20))
    P = tr.position(plan.times)
    for a, arm in enumerate(scout3.arms):
        for k in range(plan.count):
            p = ref.fk(scout3.spec, plan.q[k, a])[:3, 3] + np.asarray(arm.base)
            np.testing.assert_allclose(p, P[k], atol=1e-10)
            # velocities from the analytic profile: J qd = v (reference Jacobian)
            np.testing.assert_allclose(ref_jacobian(scout3.spec, plan.q[k, a]) @ plan.qd[k, a],
                                       tr.velocity([plan.times[k]])[0], atol=1e-8)
    np.testing.assert_allclose(plan.ee_des, P)


def test_line_traj_starts_at_the_study_joints(scout3):
    plan = make_plan(scout3, load_trajectory("line_traj"), arms="both", points=20)
    assert np.max(np.abs(plan.q[0, 0] - Q_L0)) < 1e-4
    assert np.max(np.abs(plan.q[0, 1] - Q_R0)) < 1e-4
    assert plan.warnings == []


def test_one_arm_plan_holds_the_other_where_it_is(scout3):
    plan = make_plan(scout3, load_trajectory("line_traj"), arms="left", points=10)
    assert plan.active == (True, False)
    hold = np.array([[0.0, -1.5, 1.5], [0.1, -1.6, 1.4]])
    ch = plan.channels(hold)
    np.testing.assert_allclose(ch[:, 3:], np.tile(hold[1], (10, 1)))
    np.testing.assert_allclose(ch[:, :3], plan.q[:, 0])
    assert np.all(plan.ff[:, 1] == 0)
    with pytest.raises(ValueError):
        plan.channels()


def test_single_arm_carries_the_whole_object(scout3):
    m = 0.09
    tr = load_trajectory("line_traj")
    plan = make_plan(scout3, tr, arms="left", load=m)
    g = np.asarray(scout3.spec.gravity)
    f_ref = m * (g[None] - tr.acceleration(plan.times))        # m pdd = m g - f_e
    np.testing.assert_allclose(plan.f_e, f_ref, atol=1e-12)
    np.testing.assert_allclose(plan.f_e_arm[:, 0], f_ref, atol=1e-12)
    for k in range(plan.count):
        J = ref_jacobian(scout3.spec, plan.q[k, 0])
        np.testing.assert_allclose(plan.ff[k, 0], -J.T @ f_ref[k], atol=1e-7)
    # static check at the start pose: the payload's gravity torque from the reference model
    # (arm with and without the point mass) equals the feed-forward (the start is at rest)
    tau_load = ref.gravity_torque(scout3.spec, plan.q[0, 0], m) - ref.gravity_torque(scout3.spec, plan.q[0, 0])
    np.testing.assert_allclose(plan.ff[0, 0], tau_load, atol=1e-7)
    # experiment.md: joint 3 needs about 0.42 N m to hold 0.09 kg at the start pose
    assert abs(plan.torque_est[0, 0, 2]) == pytest.approx(0.42, abs=0.01)


@pytest.mark.parametrize("share", ["old", "equal"])
def test_two_arm_shares_sum_to_the_object_wrench(scout3, share):
    m = 0.3
    tr = load_trajectory("line_traj")
    plan = make_plan(scout3, tr, arms="both", load=m, share=share)
    g = np.asarray(scout3.spec.gravity)
    f_ref = m * (g[None] - tr.acceleration(plan.times))
    np.testing.assert_allclose(plan.f_e_arm.sum(axis=1), f_ref, atol=1e-9)
    if share == "equal":
        np.testing.assert_allclose(plan.f_e_arm[:, 0], f_ref / 2, atol=1e-12)
        np.testing.assert_allclose(plan.internal, 0, atol=1e-12)
    else:
        # OLD with Qbar = I squeezes the object (control.md section 1): an internal force along Y
        assert np.max(np.abs(plan.internal[:, 1])) > 0.1 * m * 9.81
        np.testing.assert_allclose(plan.internal, plan.f_e_arm[:, 0] - f_ref / 2, atol=1e-12)
    for a in range(2):
        for k in range(plan.count):
            J = ref_jacobian(scout3.spec, plan.q[k, a])
            np.testing.assert_allclose(plan.ff[k, a], -J.T @ plan.f_e_arm[k, a], atol=1e-7)


def test_qbar_weights_move_the_share(scout3):
    tr = load_trajectory("line_traj")
    even = make_plan(scout3, tr, arms="both", load=0.3, qbars=[[1.0], [1.0]])
    light = make_plan(scout3, tr, arms="both", load=0.3, qbars=[[0.5], [1.0]])
    # a smaller Qbar gives that arm a larger share of the torque (control.md section 1)
    assert np.abs(light.ff[:, 0]).sum() > np.abs(even.ff[:, 0]).sum()
    with pytest.raises(PlanError, match="--qbar"):
        make_plan(scout3, tr, arms="both", load=0.3, qbars=[[1.0, 2.0], [1.0]])


# ---- validation: refuse with the waypoint's index and the reason -----------------------------

def points_file(tmp_path, rows, name="p.csv"):
    f = tmp_path / name
    f.write_text("t,x,y,z\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return f


def test_refuses_a_point_outside_the_workspace(scout3, tmp_path):
    f = points_file(tmp_path, [(0, 0.1, 0, 0.15), (1, 0.12, 0, 0.22), (2, 0.5, 0, 0.3), (3, 0.1, 0, 0.15)])
    # the left arm's base is 0.08 m to the world's left: [0.5, -0.08, 0.3] in its frame, the
    # shoulder 0.06 m up: sqrt(0.5^2 + 0.08^2 + 0.24^2) = 0.560 m > a2 + a3
    with pytest.raises(PlanError, match=r"^p: left arm: waypoint 2 \(t = 2\.000 s\): point .* is out "
                                        r"of reach: 0\.560 m from the shoulder"):
        make_plan(scout3, load_trajectory(f), arms="both")


def test_refuses_a_near_singular_point(scout3, tmp_path):
    # fully stretched left arm: reach a2 + a3 = 0.31 m from its shoulder, minus a hair
    r = 0.31 - 1e-5
    f = points_file(tmp_path, [(0, 0.1, 0.08, 0.15), (2, r, 0.08, 0.06), (4, 0.1, 0.08, 0.15)])
    with pytest.raises(PlanError, match=r"left arm: waypoint 1 \(t = 2\.000 s\): too close to a singularity"):
        make_plan(scout3, load_trajectory(f), arms="left")


def test_refuses_a_joint_limit(scout3, tmp_path):
    # behind the left shoulder and to the side: q1 beyond +-90 degrees
    f = points_file(tmp_path, [(0, 0.1, 0.08, 0.15), (2, -0.05, 0.2, 0.15), (4, 0.1, 0.08, 0.15)])
    with pytest.raises(PlanError, match=r"left arm: waypoint 1 \(t = 2\.000 s\): joint 1 \(shoulder_yaw\).*outside its limits"):
        make_plan(scout3, load_trajectory(f), arms="left")


def test_refuses_a_joint_faster_than_its_servo(scout3, tmp_path):
    f = points_file(tmp_path, [(0, 0.1, 0, 0.15), (0.1, 0.05, 0, 0.3)])
    tr = load_trajectory(f)
    # sampled: the analytic speed at a waypoint
    with pytest.raises(PlanError, match=r"left arm: waypoint \d+ \(t = .*\): joint \d \(\w+\) needs "
                                        r".* rad/s, beyond its servo's .* rad/s"):
        make_plan(scout3, tr, arms="both", points=20)
    # its own two points (both at rest): the segment the firmware interpolates is too fast
    with pytest.raises(PlanError, match=r"left arm: segment from waypoint 0 to 1 \(t = 0.000..0.100 s\): "
                                        r"joint 2 \(shoulder_pitch\) moves at 4.07 rad/s"):
        make_plan(scout3, tr, arms="both")


def test_refuses_non_monotonic_times(tmp_path):
    f = points_file(tmp_path, [(0, 0.1, 0, 0.15), (1.0, 0.09, 0, 0.2), (0.8, 0.07, 0, 0.25)])
    with pytest.raises(TrajectoryError, match=r"line 4 \(point 2\): time 0.8 s is not after the "
                                              r"previous point's 1.0 s"):
        load_trajectory(f)
    g = tmp_path / "p.toml"
    g.write_text("points = [[0, 0.1, 0, 0.15], [1, 0.09, 0, 0.2], [1, 0.07, 0, 0.25]]\n")
    with pytest.raises(TrajectoryError, match=r"points\[2\]: time 1.0 s is not after"):
        load_trajectory(g)


def test_refuses_waypoints_closer_than_a_millisecond_and_beyond_capacity(scout3):
    tr = load_trajectory("line_traj")
    with pytest.raises(PlanError, match="firmware holds at most 64"):
        make_plan(scout3, tr, points=65)
    with pytest.raises(PlanError, match="at least 2"):
        make_plan(scout3, tr, points=1)


def test_points_file_is_a_clamped_spline_through_its_points(tmp_path):
    rows = [(0, 0.1, 0, 0.15), (1, 0.09, 0.01, 0.2), (2.5, 0.06, -0.01, 0.26), (3, 0.05, 0, 0.3)]
    a = load_trajectory(points_file(tmp_path, rows))
    b_path = tmp_path / "same.toml"
    b_path.write_text("name = 'same'\npoints = [" + ", ".join(f"[{', '.join(map(str, r))}]"
                                                          for r in rows) + "]\n")
    b = load_trajectory(b_path)
    t = np.array([r[0] for r in rows], dtype=float)
    P = np.array([r[1:] for r in rows])
    for tr in (a, b):
        assert tr.duration == 3.0 and tr.knots == (0.0, 1.0, 2.5, 3.0)
        np.testing.assert_allclose(tr.position(t), P, atol=1e-15)
        np.testing.assert_allclose(tr.velocity([0.0, 3.0]), 0.0, atol=1e-15)     # rest to rest
        eps = 1e-7                                   # C2 at the interior knots
        for tk in t[1:-1]:
            np.testing.assert_allclose(tr.acceleration([tk - eps]), tr.acceleration([tk + eps]),
                                       atol=1e-5)
        np.testing.assert_allclose(tr.position([5.0]), P[-1:], atol=1e-15)      # rests after
    # a points trajectory's waypoints default to its own points
    from scout_host.plan import waypoint_times
    np.testing.assert_allclose(waypoint_times(a, None), t)


@pytest.mark.parametrize("text,msg", [
    ("t,x,y,z\n0,0.1,0,0.15\n1,0.1,zero,0.2\n", r"line 3 \(point 1\): column 3: expected a number"),
    ("t,x,y,z\n0.5,0.1,0,0.15\n1,0.1,0,0.2\n", r"the first point's time must be 0 s"),
    ("t,x,y,z\n0,0.1,0,0.15\n1,0.1,0.2\n", r"expected 4 numbers"),
    ("t,x,y,z\n0,0.1,0,0.15\n", r"need at least 2 points"),
    ("x,y,z\n0,0.1,0,0.15\n", r"first column must be the time"),
])
def test_bad_points_files_name_the_line(tmp_path, text, msg):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(TrajectoryError, match=msg):
        load_trajectory(f)


# ---- the firmware's integer waypoints -------------------------------------------------------

def test_encoding_and_its_crc_follow_the_protocol(scout3):
    from pymavlink.generator.mavcrc import x25crc
    plan = make_plan(scout3, load_trajectory("line_traj"), arms="both", load=0.3)
    enc = encode(plan)
    np.testing.assert_array_equal(enc.t_ms, np.rint(plan.times * 1000))
    np.testing.assert_array_equal(enc.q, np.rint(plan.q.reshape(20, 6) * 1e4))
    assert 0 < enc.ff_scale <= 1 and np.max(np.abs(enc.ff)) == 127
    np.testing.assert_allclose(enc.ff * enc.ff_scale, plan.ff.reshape(20, 6), atol=enc.ff_scale / 2 + 1e-9)
    crc = x25crc()                    # firmware/PROTOCOL.md section 5, verbatim
    for k in range(enc.count):
        crc.accumulate(struct.pack("<H6h6b", int(enc.t_ms[k]), *map(int, enc.q[k]), *map(int, enc.ff[k])))
    assert enc.crc() == crc.crc
    assert encode(make_plan(scout3, load_trajectory("line_traj"))).ff_scale == 0.0


def test_joint_move_is_slow_rest_to_rest_and_starts_inside_the_limits(scout3):
    q0 = np.array([[0.0, -1.5708, 1.5708], [0.0, -3.19, 1.5708]])     # a pot reading past a limit
    q1 = np.array([Q_L0, Q_R0])
    mv = joint_move(scout3, q0, q1)
    np.testing.assert_allclose(mv.q[0, 1, 1], -3.1416)                 # clamped to the limit
    np.testing.assert_allclose(mv.q[-1], q1)
    np.testing.assert_allclose(mv.qd[[0, -1]], 0.0, atol=1e-12)
    from scout_host.plan import speed_capacity
    assert np.max(np.abs(mv.qd) / speed_capacity(scout3)) <= 0.25 + 1e-9
    assert mv.times[-1] > mv.times[-2]                                 # the dwell

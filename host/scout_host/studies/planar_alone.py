"""Why the planar circle's left arm alone carries 2.13 kg here and 1.09 kg in the study: the
readings of the study that could explain it, each tested (`scout-host study planar-circle-alone`).

Tool: the feed-forward capacity. Along the desired motion the torque an arm needs is
h(p) = h0 + p hp (the payload is a parameter of the one model, so h is affine in it), and the
tracking of these laws is close enough that the commanded input is h to within a few newton
metres; the largest p with h(t) inside the actuator bounds at every sample is then an estimate
of the DLCC, and says which joint binds and when, in a fraction of a second per reading. It
agrees with the simulated bisection on the nominal setup (rows 'nominal'), which is what makes
it usable for the other readings; the readings that change the closed loop itself (start at
rest) are simulated.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np

from .registry import case
from .report import CaseResult, Row
from .tasks import evaluate

STUDY_LEFT, STUDY_RIGHT = 1.09, 2.29
OFFSETS = (0.0, math.pi)          # the grippers' angle relative to psi (left, right)


def capacity(robot, traj, arm: int, q0=None, angle_offset=None, bound: str = "dc",
             payload_count: float = 1.0, samples: int = 1501) -> dict:
    """Feed-forward capacity of one arm alone (module doc). bound: 'dc' (the DC-motor line of the
    description, Robot.torque_bounds), 'abs' (u_max = stall - slope |qd|, u_min = -u_max), 'stall'
    (+-stall); payload_count: how many times the payload's torque is counted (1 = once)."""
    from scout_model.multiarm import plan_arm
    a = robot.arms[arm]
    off = OFFSETS[arm] if angle_offset is None else angle_offset
    ts = np.linspace(0.0, traj.duration, samples)
    p = plan_arm(robot, traj, ts, a.base, a.initial_q if q0 is None else q0, "planar", off)
    r0, r1 = robot.with_payload(0.0), robot.with_payload(1.0)
    h0 = np.array([r0.inverse_dynamics(*s) for s in zip(p.q, p.qd, p.qdd)])
    hp = payload_count * (np.array([r1.inverse_dynamics(*s) for s in zip(p.q, p.qd, p.qdd)]) - h0)
    s, slope = robot.u_stall, robot.u_stall / robot.w_nl
    if bound == "dc":
        lo, hi = robot.torque_bounds(p.qd)
    elif bound == "abs":
        hi = s - slope * np.abs(p.qd)
        lo = -hi
    elif bound == "stall":
        hi, lo = np.broadcast_to(s, p.qd.shape), np.broadcast_to(-s, p.qd.shape)
    else:
        raise ValueError(f"unknown bound {bound!r} (dc | abs | stall)")
    if np.any(h0 > hi) or np.any(h0 < lo):
        return {"kg": None, "t": None, "joint": None, "q0": p.q[0].tolist()}
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(hp > 0, (hi - h0) / hp, np.where(hp < 0, (lo - h0) / hp, np.inf))
    k, j = np.unravel_index(np.argmin(c), c.shape)
    return {"kg": float(c[k, j]), "t": float(ts[k]), "joint": int(j + 1), "q0": p.q[0].tolist(),
            "h0": float(h0[k, j]), "hp": float(hp[k, j]), "bound": float(hi[k, j] if hp[k, j] > 0 else lo[k, j])}


def by_hand_t0(robot, q, qd1: float) -> dict:
    """Joint 1's gravity torque of a planar arm at q from the description's links alone (sum of
    m_i g times the horizontal COM offsets, link angles accumulated by hand), the payload's per
    kg at the tip, and the DC-motor bound at joint velocity qd1."""
    spec = robot.spec
    g = -spec.gravity[1]
    ang, x, tau = 0.0, 0.0, 0.0
    for k, (dh, ln) in enumerate(zip(spec.dh, spec.links)):
        ang += q[k]
        com_along = dh.a + ln.com[0]            # COM in frame k: (-(a - c), 0, 0) from the distal end
        tau += ln.mass * g * (x + com_along * math.cos(ang))
        x += dh.a * math.cos(ang)
    s = spec.joints[0].actuator
    return {"gravity_Nm": tau, "per_kg_Nm": g * x, "bound_Nm": s.stall_torque * (1 - qd1 / s.no_load_speed)}


def _variant(robot, **fields):
    """The robot of a changed description (its own model; derived and cached on first use)."""
    from scout_model.model import Robot
    spec = dataclasses.replace(robot.spec, **fields)
    tag = hashlib.sha256(f"{robot.spec.digest}:{fields!r}".encode()).hexdigest()
    return Robot(dataclasses.replace(spec, digest=tag))


def _traj_variant(traj, sx=1, sy=1, sa=1):
    x, y, a = traj.pos_expr
    return dataclasses.replace(traj, pos_expr=(x * sx, y * sy, a * sa), name=traj.name + "-variant")


@case("planar-circle-alone", "Planar circle, each arm alone: why the left arm's 1.09 kg is not "
      "reproduced (readings tested)", minutes=3, robots=("planar3",))
def planar_circle_alone(ctx) -> CaseResult:
    from scout_model.model import load_robot
    from scout_model.trajectory import load_trajectory

    from .planar import TOL, alone, coop
    r = load_robot("planar3")
    tr = load_trajectory("planar_circle")
    ctx.say("  simulated DLCC of each arm alone (the planar-circle case's rows)")
    sim = ctx.dlcc({"left": alone(0, "planar_circle"), "right": alone(1, "planar_circle")}, hi=4.0, tol=TOL)

    def cap(label, note="", robot=r, traj=tr, left=None, right=None, **kw):
        """One reading: each arm's feed-forward capacity (kw: bound, payload_count)."""
        lc = capacity(robot, traj, 0, **kw, **(left or {}))
        rc = capacity(robot, traj, 1, **kw, **(right or {}))
        res[label] = {"left": lc, "right": rc}
        lt = "fails with no payload" if lc["kg"] is None else f"joint {lc['joint']} at t = {lc['t']:.2f} s"
        rt = ("fails with no payload" if rc["kg"] is None else
              f"{rc['kg']:.3f} kg (study 2.29), joint {rc['joint']} at t = {rc['t']:.2f} s")
        rows.append(Row(f"left_{label.replace(' ', '_')}", f"left alone, {label}", lc["kg"], "kg", STUDY_LEFT,
                        digits=3, note=f"{lt}; right: {rt}" + (f"; {note}" if note else "")))

    rows, res = [], {}
    # the nominal setup: by hand at t = 0, feed-forward, simulated
    from scout_model.multiarm import plan_arm, simulate_arms
    pl = plan_arm(r, tr, np.array([0.0]), r.arms[0].base, r.arms[0].initial_q, "planar", 0.0)
    hand = by_hand_t0(r, r.arms[0].initial_q, float(pl.qd[0, 0]))
    rows += [
        Row("hand_gravity_j1", "left, t = 0, joint 1 gravity torque by hand at the stated q_l(0)",
            hand["gravity_Nm"], "N m", None, note="sum of m_i g x_COM,i from the description's links"),
        Row("hand_per_kg_j1", "left, t = 0, joint 1 torque per kg at the gripper", hand["per_kg_Nm"], "N m/kg",
            None, note="g times the gripper's horizontal distance from the base (2.0 m)"),
        Row("hand_bound_j1", "left, t = 0, joint 1 bound at qd1(0)", hand["bound_Nm"], "N m", None,
            note=f"100 (1 - qd1 / 5), qd1(0) = {pl.qd[0, 0]:.3f} rad/s: the path moves at 0.5 m/s from t = 0"),
        Row("hand_capacity", "left, t = 0: static capacity by hand",
            (hand["bound_Nm"] - hand["gravity_Nm"]) / hand["per_kg_Nm"], "kg", STUDY_LEFT,
            note=f"at 1.09 kg joint 1 would need {hand['gravity_Nm'] + 1.09 * hand['per_kg_Nm']:.1f} of the "
                 f"{hand['bound_Nm']:.1f} N m it has"),
        Row("sim_left", "left alone, simulated DLCC (exact SDRE)", sim["left"]["dlcc_kg"], "kg", STUDY_LEFT,
            digits=4, note=f"binds: joint {sim['left']['first_fail']['joint']} at t = "
                           f"{sim['left']['first_fail']['t_s']:.3f} s"),
        Row("sim_right", "right alone, simulated DLCC (exact SDRE)", sim["right"]["dlcc_kg"], "kg", STUDY_RIGHT,
            digits=4, note=f"binds: joint {sim['right']['first_fail']['joint']} at t = "
                           f"{sim['right']['first_fail']['t_s']:.3f} s"),
    ]
    ctx.say("  feed-forward capacity under each reading")
    cap("nominal", "our setup (feed-forward estimate of the two rows above)")
    cap("bound |qd|", "u_max = stall - slope |qd|: motion never helps", bound="abs")
    cap("bound = stall", "no velocity term in the bound", bound="stall")
    cap("payload counted twice", "the payload in the arm's model AND as an object wrench", payload_count=2.0)
    cap("object turns CW", traj=_traj_variant(tr, sa=-1))
    cap("circle run CW", "Y = -0.5 sin t", traj=_traj_variant(tr, sy=-1))
    cap("left gripper reversed", "psi_l = psi + pi (link 3 pointing back), right psi_r = psi",
        left={"angle_offset": math.pi, "q0": [0.0, 0.5, 2.6]}, right={"angle_offset": 0.0, "q0": [-2.5, -2.7, 5.2]})
    cap("other elbow", "both arms on the mirrored elbow branch",
        left={"q0": [0.6069, -1.6333, 1.0265]}, right={"q0": [2.5074, 2.6811, -2.0]})
    ctx.say("  gravity along +Y (a derived variant model)")
    cap("gravity +Y", robot=_variant(r, gravity=(0.0, 9.81, 0.0), name="planar3-gplus"))

    # readings that change the closed loop: start at rest (a velocity jump onto the path)
    rest = []
    for arm in (0, 1):
        a = r.arms[arm]
        p0 = plan_arm(r, tr, np.array([0.0]), a.base, a.initial_q, "planar", OFFSETS[arm])
        run = simulate_arms([r], tr, law="exact", bases=[a.base], q0s=[a.initial_q], angle_offsets=[OFFSETS[arm]],
                            ik_task="planar", duration=0.3, initial_errors=[np.r_[np.zeros(3), -p0.qd[0]]])
        rest.append(run.min_margin)
    rows.append(Row("left_start_at_rest", "left alone, start at rest, no payload: smallest margin", rest[0][0],
                    "N m", None, note=f"joint {rest[0][3] + 1} at t = {rest[0][1]:.3f} s; right: {rest[1][0]:.1f} N m "
                    "(both fail with no payload: the velocity jump meets gains of 3162 N m/rad)"))
    # 'alone' as OLD with the other arm's Qbar -> large: that arm's torque -> 0, so the object holds it up
    qb = evaluate(dataclasses.replace(coop("planar_circle", payload=1e-3), qbar_scale=(1.0, 1e4),
                                      duration=0.05))
    rows.append(Row("left_qbar_extreme", "'alone' as OLD with Qbar_r = 1e4 I, 1 g object: smallest margin",
                    None if qb is None else qb["min_margin"], "N m", None,
                    note="OLD drives the right arm's torque to zero, so the object (the left arm) must hold the "
                         "right arm up: infeasible with no payload, so the study's 'alone' is not this"))
    notes = [
        "Feed-forward capacity: the torque h0 + p hp of the desired motion (inverse dynamics of the one "
        "model) against the bounds, min over time and joints (module doc of planar_alone.py). It agrees "
        "with the simulated bisection on the nominal setup within ~1 %.",
        "What pins the left arm's number: it binds at t = 0, where everything is stated by the study "
        "(q_l(0), link lengths, masses, COM distances, joint 1's stall torque and no-load speed, and the "
        "path's speed of 0.5 m/s at t = 0). The hand calculation then leaves 2.1..2.2 kg, and no reading of "
        "the trajectory's shape, orientation, direction or elbow branch changes t = 0 enough; the bound "
        "models move the right arm by -20..0 % (the study's 2.29 lies between the |qd| and stall-only "
        "bounds and our DC line) but the left arm by at most 0 / +13 %.",
        "The one reading that lands on 1.09 kg (the payload counted twice for the left arm: 1.08 kg) "
        "would halve the right arm's number too (1.23 kg against the study's 2.29), so it is not a "
        "consistent explanation; we keep the stated setup and report the left arm's difference as "
        "unexplained by the study's stated data (its figure for this case is not given in numbers).",
    ]
    return CaseResult("planar-circle-alone", "Planar circle, each arm alone: readings of the study tested",
                      rows, notes=notes, details={"feed_forward": res, "simulated": sim, "hand_t0": hand})

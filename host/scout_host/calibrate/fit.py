"""The fits of the calibration (the model in command.py's docstring): pot gain and offset and
servo stiffness from held poses, damping from slews; and the pulse -> angle and angle -> volts
maps of the firmware's parameters they rest on."""
from __future__ import annotations

import numpy as np

from ..errors import UserError
from ..link.contract import CHANNELS

MIN_G_NM = 0.02         # poses with |g| below this carry no stiffness information (deadband)
E_CLIP_RAD = 0.15       # joint this far behind its arrived pulse: amplifier at the supply (the
                        # description's full drive is at 40 us = 0.07 rad beyond a 0.004 rad band)


def fit_slew(dq, dt, gdt, min_each: int = 2) -> dict | None:
    """Least squares of c dq - s S dt = -integral(g dt) over stretches of slewing (the steady
    slew c w = s S - g integrated: a stretch of dt seconds moved dq, g the model's gravity torque
    along it, s = sign(dq)): the damping c and S = stall - Coulomb at full drive. Positions, not
    differences of them, carry the result, so the pots' quantization enters once per stretch.
    None when either direction has fewer than `min_each` stretches."""
    dq, dt, gdt = (np.asarray(x, dtype=float) for x in (dq, dt, gdt))
    s = np.sign(dq)
    if min(np.sum(s > 0), np.sum(s < 0)) < min_each:
        return None
    X = np.column_stack([dq, -s * dt])
    (c, S), *_ = np.linalg.lstsq(X, -gdt, rcond=None)
    r = (X @ np.array([c, S]) + gdt) / dt
    return {"damping": float(c), "stall_eff": float(S), "no_load_speed_eff": float(S / c),
            "slew_samples": [int(np.sum(s > 0)), int(np.sum(s < 0))],
            "slew_residual_Nm": float(np.sqrt(np.mean(r ** 2)))}


SLEW_STRETCH = 4        # telemetry intervals per stretch (80 ms at 50 Hz)


def slew_rows(robot, rows, res: dict, prm: dict, joint: int, load: float = 0.0):
    """Stretches of one slew's telemetry rows, per channel of `joint`: runs of samples with the
    pulse at its final target and the joint > E_CLIP_RAD behind it, cut into SLEW_STRETCH
    intervals. Angles through the fitted potentiometers, g from the model at each sample
    (trapezoid). Returns {ch: (dq list, dt list, integral of g dt list)}."""
    model = robot.with_payload(load) if load > 0 else robot
    n, A = robot.n, len(robot.arms)
    out = {}
    t = np.array([r["time_boot_ms"] for r in rows], dtype=float) * 1e-3
    q = np.empty((len(rows), A * n))
    for c, ch in enumerate(CHANNELS[:A * n]):
        v = pot_volts(prm, ch, np.array([r[f"q_{ch}"] for r in rows]))
        q[:, c] = (v - res[ch]["pot_offset"]) / res[ch]["pot_gain"]
    for a in range(A):
        c = a * n + joint
        ch = CHANNELS[c]
        pulse = np.array([r[f"pulse_us_{ch}"] for r in rows])
        target = np.array([r[f"target_us_{ch}"] for r in rows])
        lag = servo_angle(prm, ch, pulse) - q[:, c]
        on = (pulse == target) & (np.abs(lag) > E_CLIP_RAD)
        g = np.array([model.g(q[i, a * n:(a + 1) * n])[joint] for i in range(len(rows))])
        runs, cur = [], []
        for i in range(len(rows)):
            if on[i] and (not cur or (np.sign(lag[i]) == np.sign(lag[cur[-1]])
                                      and t[i] > t[cur[-1]])):
                cur.append(i)
            else:
                runs.append(cur)
                cur = [i] if on[i] else []
        runs.append(cur)
        dqs, dts, gdts = [], [], []
        for run in runs:
            for k in range(0, len(run) - 1, SLEW_STRETCH):
                idx = run[k:k + SLEW_STRETCH + 1]
                if len(idx) < 2:
                    continue
                dq = q[idx[-1], c] - q[idx[0], c]
                if np.sign(dq) != np.sign(lag[idx[0]]):
                    continue
                dqs.append(float(dq))
                dts.append(float(t[idx[-1]] - t[idx[0]]))
                gdts.append(float(np.trapezoid(g[idx], t[idx])))
        prev = out.get(ch, ([], [], []))
        out[ch] = (prev[0] + dqs, prev[1] + dts, prev[2] + gdts)
    return out


def fit_channel(V, q_servo, g, observable: bool, approach=None):
    """Least squares of V = O + G q - (G/k) g - (G b) sgn(g) for a joint gravity loads, or of
    V = O + G q - (G b) s for one it does not (s = +-1, the side the servo approached from: an
    unloaded servo stops at the edge of its deadband). Returns a dict."""
    V, q_servo, g = (np.asarray(x, dtype=float) for x in (V, q_servo, g))
    use = np.ones(len(V), dtype=bool)
    cols = [np.ones(len(V)), q_servo]
    if not observable and approach is not None:
        s = np.sign(np.asarray(approach, dtype=float))
        if min(np.sum(s > 0), np.sum(s < 0)) >= 3:
            cols.append(-s)
    band = False
    if observable:
        # the deadband shifts a loaded servo by b sgn(g): fitted when both signs occur at
        # enough poses, otherwise only the majority sign is used (b then moves the offset)
        use = np.abs(g) >= MIN_G_NM
        pos, neg = int(np.sum(use & (g > 0))), int(np.sum(use & (g < 0)))
        if min(pos, neg) >= 3:
            band = True
        else:
            use &= (g > 0) if pos > neg else (g < 0)
        cols.append(-g)
        if band:
            cols.append(-np.sign(g))
    X = np.column_stack(cols)[use]
    if len(X) < X.shape[1] + 1:
        raise UserError(f"calibration: {len(X)} usable poses for {X.shape[1]} unknowns")
    coef, *_ = np.linalg.lstsq(X, V[use], rcond=None)
    O, G = coef[0], coef[1]
    res = {"pot_offset": float(O), "pot_gain": float(G), "poses": int(use.sum()),
           "residual_mV": float(1e3 * np.sqrt(np.mean((X @ coef - V[use]) ** 2)))}
    if not observable and len(coef) > 2:
        res["deadband_rad"] = float(coef[2] / G)
    if observable:
        res["k_servo"] = float(G / coef[2]) if coef[2] > 0 else None
        res["deadband_rad"] = float(coef[3] / G) if band else None
        res["sag_range_rad"] = float(np.ptp(g[use]) / (G / coef[2])) if coef[2] > 0 else None
    return res


def fit(robot, samples, load: float = 0.0, iterations: int = 3) -> dict:
    """samples: list of dicts with V (6,), q_servo (6,). Returns {channel: result}."""
    model = robot.with_payload(load) if load > 0 else robot
    n, A = robot.n, len(robot.arms)
    V = np.array([s["V"] for s in samples])
    qs = np.array([s["q_servo"] for s in samples])
    approach = np.array([s.get("approach", np.zeros(A * n)) for s in samples])
    # a joint has observable stiffness when gravity loads it at some pose
    q_est = qs.copy()
    res = {}
    for _ in range(iterations):
        g = np.array([np.concatenate([model.g(q[a * n:(a + 1) * n]) for a in range(A)])
                      for q in q_est])
        res = {}
        for c, ch in enumerate(CHANNELS[:A * n]):
            observable = bool(np.max(np.abs(g[:, c])) >= 5 * MIN_G_NM)
            res[ch] = fit_channel(V[:, c], qs[:, c], g[:, c], observable, approach[:, c])
        q_est = np.column_stack([(V[:, c] - res[ch]["pot_offset"]) / res[ch]["pot_gain"]
                                 for c, ch in enumerate(CHANNELS[:A * n])])
    return res



def servo_angle(p: dict, ch: str, pulse_us):
    lo, hi = p[f"{ch}_PULSE_MIN"], p[f"{ch}_PULSE_MAX"]
    a0, a1 = p[f"{ch}_ANG_MIN"], p[f"{ch}_ANG_MAX"]
    return a0 + (np.asarray(pulse_us, dtype=float) - lo) * (a1 - a0) / (hi - lo)


def pot_volts(p: dict, ch: str, q_meas):
    return p[f"{ch}_POT_OFFS"] + p[f"{ch}_POT_GAIN"] * np.asarray(q_meas, dtype=float)



def fit_damping(robot, res: dict, prm: dict, slews: list, load: float = 0.0) -> None:
    """Adds each channel's damping result to res (see the module's docstring)."""
    n = robot.n
    per = {}
    for j, rows in slews:
        for ch, cols in slew_rows(robot, rows, res, prm, j, load).items():
            prev = per.get(ch, ([], [], []))
            per[ch] = tuple(p + x for p, x in zip(prev, cols))
    for c, ch in enumerate(CHANNELS[:len(robot.arms) * n]):
        j = c % n
        joint = robot.joints[j]
        model = joint.actuator.stall_torque / joint.actuator.no_load_speed + joint.friction.viscous
        r = res[ch]
        r["damping_model"] = model
        if ch not in per:
            r["damping_observable"] = False
            r["damping_note"] = ("no gravity torque on this joint (vertical axis): a slew shows only "
                                 "S / c, its no-load speed" if "k_servo" not in r else
                                 "not slewed")
            continue
        f = fit_slew(*per[ch])
        if f is None:
            r["damping_observable"] = False
            r["damping_note"] = (f"too few stretches on the motor line ({len(per[ch][0])}): "
                                 "is WP_HANDOFF 0 (NEXT)?")
            continue
        r.update(f)
        r["damping_observable"] = True
        k = r.get("k_servo")
        if k and f["stall_eff"] / k > E_CLIP_RAD:
            r["damping_note"] = (f"full drive needs {f['stall_eff'] / k:.3f} rad of error, more "
                                 f"than the {E_CLIP_RAD} rad the slew samples were chosen by")



"""Signed commands on the real firmware ELF in simavr (tests/firmware/sim_harness): a key
provisioned over the link, signed commands and a signed upload taken, unsigned / wrongly signed /
replayed ones refused and counted, the run's control schedule untouched by the checks; and the
figure: CPU cycles of one signature check on the ATmega2560 (marker PA2, cycle-stamped edges),
written to build/robustness/signing.json and .md. A second run floods the link with wrongly
signed frames during a run: the firmware keeps its schedule and heartbeat and does not reset."""
import json
import statistics

import pytest

from fwtest import BUILD, START_POSE, parse, run_make, run_sim

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
T0 = 400_000_000_000
F_CPU = 16_000_000
START, DETACH, ATTACH = 1, 6, 5
CR_AUTH = 8


@pytest.fixture(scope="session")
def harness(firmware_build):
    run_make("firmware-sim-harness")
    return BUILD / "firmware" / "sim_harness"


def signer(m, key=KEY, ts=T0 + 1000, link_id=0):
    s = m.MAVLink(None, srcSystem=255, srcComponent=190)
    s.signing.secret_key, s.signing.link_id = key, link_id
    s.signing.timestamp, s.signing.sign_outgoing = ts, True
    return s


def spans_in(marks, t0_ms, t1_ms):
    return [(r, w) for r, w in marks if t0_ms * 16000 <= r < t1_ms * 16000]


def pack_in_time_order(plan):
    """plan: (t_ms, sender, message or raw bytes); signed frames get their timestamps in the
    order they go on the wire, as a real sender's would."""
    out = []
    for t, sender, msg in sorted(plan, key=lambda x: x[0]):
        out.append((t, msg if isinstance(msg, bytes) else msg.pack(sender)))
    return out


def test_signed_commands_on_the_mcu(harness, mav):
    plain = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    host = signer(mav)
    hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    cmd = mav.MAVLink_scout_command_message
    plan = [(100, plain, mav.MAVLink_setup_signing_message(1, 1, list(KEY), T0))]
    plan += [(t, host, hb) for t in range(400, 4000, 200)]
    detach = cmd(1, 1, DETACH, 1, 0).pack(signer(mav, ts=T0 + 5000, link_id=3))  # a 2nd link
    plan += [(500, None, detach),
             (700, plain, cmd(1, 1, ATTACH, 2, 0)),                         # unsigned
             (900, signer(mav, OTHER_KEY, T0 + 10**6), cmd(1, 1, ATTACH, 3, 0)),  # wrong key
             (1100, None, detach),                                           # replay
             (1300, host, cmd(1, 1, ATTACH, 4, 0))]
    target = [q + d for q, d in zip(START_POSE, (0.1, 0.1, -0.1, -0.1, 0.1, -0.1))]
    plan.append((1500, host, mav.MAVLink_scout_traj_count_message(1, 1, 11, 2, 0.0)))
    for k, (t, q) in enumerate([(0, START_POSE), (400, target)]):
        plan.append((1560 + 60 * k, host, mav.MAVLink_scout_traj_item_message(
            1, 1, 11, k, t, [round(x * 1e4) for x in q], [0] * 6)))
    plan.append((1800, host, cmd(1, 1, START, 5, 11)))
    sched = pack_in_time_order(plan)
    _, uart, pulses, marks = run_sim(harness, 4100, START_POSE, sched)
    msgs = parse(mav, uart)
    assert "BAD_DATA" not in {m.get_type() for m in msgs}
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    assert "Scout: signing key set" in texts
    acks = {m.nonce: (m.result, m.state) for m in msgs if m.get_type() == "SCOUT_COMMAND_ACK"}
    assert acks == {1: (0, 1), 2: (CR_AUTH, 1), 3: (CR_AUTH, 1), 4: (0, 2), 5: (0, 3)}
    tacks = [m for m in msgs if m.get_type() == "SCOUT_TRAJ_ACK"]
    assert tacks and tacks[0].result == 0 and tacks[0].seq == 2
    st = [m for m in msgs if m.get_type() == "SCOUT_STATUS"]
    last = st[-1]
    assert (last.signing, last.rx_unsigned, last.rx_bad_sig, last.rx_replay) == (1, 1, 1, 1)
    assert last.state == 5 and last.overruns == 0  # the run ended (DONE), never late
    assert last.sign_timestamp == T0 + 5000  # the newest accepted (the DETACH of link 3)
    # the cycle figure: a check runs in steps (PA2 high spans) between control updates; checks
    # never overlap (one frame is held at a time), so the spans in time order chunk into checks
    spans = sorted(marks[2])
    n_signed = sum(1 for _, d in sched if d[2] & 1)
    replays = [s for s in spans if s[1] < 5000]  # refused on its timestamp, before any hashing
    assert len(replays) == 1
    steps = [s for s in spans if s[1] >= 5000]
    n_checks = n_signed - 1
    assert len(steps) % n_checks == 0 and len(steps) // n_checks >= 2
    k = len(steps) // n_checks
    groups = [steps[i:i + k] for i in range(0, len(steps), k)]
    checks = sorted(sum(w for _, w in g) for g in groups)
    latency = sorted(g[-1][0] + g[-1][1] - g[0][0] for g in groups)  # first step to verdict
    replay = replays[0][1]
    upd = [w for _, w in marks[0]]
    # no check runs inside a control update or delays the next one
    rises = sorted(r for r, _ in marks[0])
    for r, w in marks[2]:
        assert not any(u <= r < u + uw for u, uw in marks[0])
        nxt = [u for u in rises if u > r]
        assert not nxt or nxt[0] >= r + w
    fig = {
        "what": "one MAVLink 2 signature check on the ATmega2560 at 16 MHz (simavr): SHA-256 over "
                "key + header + payload + CRC + link id + timestamp (2 blocks), compare, timestamp "
                "rules; sum of the check's steps (marker PA2 high spans)",
        "checks": len(checks), "steps_per_check": k,
        "step_cycles_max": max(w for _, w in steps),
        "latency_ms_median": round(statistics.median(latency) / F_CPU * 1e3, 2),
        "latency_ms_max": round(max(latency) / F_CPU * 1e3, 2),
        "cycles_min": min(checks), "cycles_median": int(statistics.median(checks)),
        "cycles_max": max(checks),
        "ms_max": round(max(checks) / F_CPU * 1e3, 3),
        "replay_refusal_cycles": replay,
        "status_sig_cycles_last": last.sig_cycles,
        "control_update_cycles_max": max(upd),
        "overruns": last.overruns,
        "stack_free_bytes": last.stack_free, "ram_static_bytes": last.ram_static,
        "refused": {"unsigned": last.rx_unsigned, "bad_signature": last.rx_bad_sig,
                    "replay": last.rx_replay},
    }
    assert abs(last.sig_cycles - fig["cycles_median"]) < 0.05 * fig["cycles_median"]
    out = BUILD / "robustness"
    out.mkdir(parents=True, exist_ok=True)
    (out / "signing.json").write_text(json.dumps(fig, indent=2) + "\n")
    (out / "signing.md").write_text(
        "# Cost of verifying one signed frame (ATmega2560, 16 MHz, simavr)\n\n"
        "| checks | steps per check, step max (cycles) | check cycles min / median / max | "
        "check ms max | first step to verdict ms median / max | firmware's own count (last) | "
        "control update max (cycles) | overruns | stack free B | static RAM B |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
        f"| {fig['checks']} | {k}, {fig['step_cycles_max']} | "
        f"{fig['cycles_min']} / {fig['cycles_median']} / {fig['cycles_max']}"
        f" | {fig['ms_max']} | {fig['latency_ms_median']} / {fig['latency_ms_max']} | "
        f"{fig['status_sig_cycles_last']} | "
        f"{fig['control_update_cycles_max']} | {fig['overruns']} | {fig['stack_free_bytes']} | "
        f"{fig['ram_static_bytes']} |\n\n"
        "Refused in the run: unsigned 1, wrong key 1, replay 1 (all counted in SCOUT_STATUS).\n")
    print("\n" + json.dumps(fig))


def test_flood_of_bad_signatures_keeps_schedule(harness, mav):
    """1.8 s of back-to-back frames signed with a wrong key during a run: the checks are paced by
    the control schedule (none delays an update), the UART ring overflows (counted), the host's
    heartbeats are crowded out so the firmware holds (the safe reaction), it never resets."""
    plain = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    host, bad = signer(mav), signer(mav, OTHER_KEY, T0 + 10**6)
    hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    far = [q + d for q, d in zip(START_POSE, (0.1, 0.1, -0.1, -0.1, 0.1, -0.1))]
    plan = [(100, plain, mav.MAVLink_setup_signing_message(1, 1, list(KEY), T0)),
            (500, host, mav.MAVLink_scout_traj_count_message(1, 1, 11, 2, 0.0))]
    for k, (t, q) in enumerate([(0, START_POSE), (3000, far)]):
        plan.append((560 + 60 * k, host, mav.MAVLink_scout_traj_item_message(
            1, 1, 11, k, t, [round(x * 1e4) for x in q], [0] * 6)))
    plan.append((800, host, mav.MAVLink_scout_command_message(1, 1, START, 1, 11)))
    flood = b"".join(mav.MAVLink_scout_command_message(1, 1, ATTACH, k, 0).pack(bad)
                     for k in range(600))  # 600 frames of 32 B: 1.8 s at line rate
    plan += [(1200, None, flood)] + [(t, host, hb) for t in range(400, 4400, 200)]
    _, uart, _, marks = run_sim(harness, 4500, START_POSE, pack_in_time_order(plan))
    msgs = parse(mav, uart)
    acks = [m for m in msgs if m.get_type() == "SCOUT_COMMAND_ACK"]
    assert acks and (acks[0].nonce, acks[0].result) == (1, 0)  # the run started
    hbs = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert len(hbs) == 5 and all(m.custom_mode != 0 for m in hbs[1:])  # no reboot
    st = [m for m in msgs if m.get_type() == "SCOUT_STATUS"][-1]
    print(f"\nflood: rx_bad_sig {st.rx_bad_sig}, rx_bad {st.rx_bad}, rx_overflow {st.rx_overflow}, "
          f"checks {len(marks[2])}, state {st.state}, flags {st.flags}, losses {st.link_losses}, "
          f"replay {st.rx_replay} ignored {st.rx_ignored} unsigned {st.rx_unsigned}")
    assert st.reset_cause == 1  # still the power-on of the start
    assert st.state in (3, 4, 5) and st.overruns == 0
    # frames cut by the overflow fail their CRC (rx_bad) or are skipped while the parser hunts
    # for the next start byte; the whole ones are checked and refused
    assert st.rx_bad_sig > 10 and st.rx_overflow > 1000 and st.rx_bad > 10
    periods = [b - a for (a, _), (b, _) in zip(marks[0], marks[0][1:])]
    assert max(periods) < 51 * 16000  # control updates stayed on their 50 ms grid
    for r, w in marks[2]:  # and no check ran into one
        assert not any(u <= r < u + uw or r <= u < r + w for u, uw in marks[0])

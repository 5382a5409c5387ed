"""Signed commands at the product default (CTRL_PERIOD_MS = 5, 200 Hz) on the real firmware in
the closed loop: a key provisioned at connect, then everything the host sends is signed
(heartbeats, parameters, upload, START). During the line_traj run the host sends signed
commands and PARAM_SETs, an unsigned one, one signed with another key, a replay, and a burst (a
signed command with three reads right behind it). The firmware's own overrun counter stays 0 counted from boot (no
RESET_STATS), no received byte is lost, and every frame gets the verdict it got before the
check was split into steps. The figures (cycles of one step, check latency) are written to
build/hil/signed_200hz.json; the bench re-measures them (`make bench`)."""
import json
from pathlib import Path

import numpy as np
import pytest

from scout_bench import experiment as ex


REPO = Path(__file__).resolve().parents[2]
KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
T0 = 400_000_000_000  # signing timestamp, 10 us units since 2015
ATTACH, CR_AUTH = 5, 8
FL_OVERRUN = 0x0040
F_CPU = 16_000_000


def signed(m, key, ts):
    s = m.MAVLink(None, srcSystem=255, srcComponent=190)
    s.signing.secret_key, s.signing.link_id = key, 0
    s.signing.timestamp, s.signing.sign_outgoing = ts, True
    return s


def target(link):
    return link.target.sysid, link.target.compid


def provision(link):
    """SETUP_SIGNING (unsigned: no key yet), then the link signs all it sends (its own
    timestamps, not the wall clock's: the run repeats)."""
    m = link.mavlink
    # no heartbeat between the key's arrival and the link signing: the firmware would count it
    # (rx_unsigned), where the plan's one unsigned command is what the count must show
    link.heartbeats = False
    link.send(m.MAVLink_setup_signing_message(*target(link), list(KEY), T0))
    assert link.wait_for(lambda x: x.get_type() == "STATUSTEXT"
                         and x.text == "Scout: signing key set", 1.0)
    link.mav.signing.secret_key, link.mav.signing.link_id = KEY, 0
    link.mav.signing.timestamp, link.mav.signing.sign_outgoing = T0, True
    link.mav.signing.allow_unsigned_callback = lambda mav, msg_id: True  # the firmware's frames
    link.heartbeats = True


def plan(link):
    """(seconds after START, label, frame bytes or a function that packs them when sent, so that
    signed frames get their timestamps in the order they go on the wire); labels: the verdict."""
    m = link.mavlink
    cmd = lambda n: m.MAVLink_scout_command_message(*target(link), ATTACH, n, 0)
    pset = m.MAVLink_param_set_message(*target(link), b"VEL_TAU_MS", 20.0, 9)
    pread = lambda i: m.MAVLink_param_request_read_message(*target(link), b"", i)
    first = {}

    def ok_first():
        first["bytes"] = cmd(100).pack(link.mav)
        return first["bytes"]

    def burst():
        """A signed command and, right behind it, three reads that need no signature (unsigned,
        32 B each): they wait in the UART ring while the command is checked (142 B in all)."""
        plain = m.MAVLink(None, srcSystem=255, srcComponent=190)
        return cmd(103).pack(link.mav) + b"".join(pread(i).pack(plain) for i in range(3))

    out = [(0.2, "ok", ok_first),
           (0.4, "unsigned", lambda: cmd(101).pack(m.MAVLink(None, srcSystem=255, srcComponent=190))),
           (0.6, "bad_sig", lambda: cmd(102).pack(signed(m, OTHER_KEY, T0 + 10**9))),
           (0.8, "replay", lambda: first["bytes"]),
           (1.0, "burst", burst)]
    for k, t in enumerate(np.arange(1.3, 2.9, 0.3)):
        out.append((float(t), "ok", lambda k=k: cmd(110 + k).pack(link.mav)))
        out.append((float(t) + 0.05, "param", lambda: pset.pack(link.mav)))
    return out


@pytest.fixture(scope="module")
def run(elf_200hz, bridge_exe):
    marks = {0: [], 2: []}
    rise = {}
    sched = {}

    def on_reply(sim, r):
        for cyc, idx, level in r.markers:
            if level:
                rise[idx] = cyc
            elif idx in rise and idx in marks:
                s = rise.pop(idx)
                marks[idx].append((s, cyc - s))

    def after_start(link, now):
        if "plan" not in sched:
            sched["plan"], sched["sent"] = plan(link), []
        while sched["plan"] and now >= sched["plan"][0][0]:
            t, label, pack = sched["plan"].pop(0)
            data = pack()
            link.port.write(data)
            sched["sent"].append((t, label, data))

    res = ex.run_line(elf_200hz, case="both", payload=0.3, settle=0.5, bridge=bridge_exe,
                      params={"CTRL_PERIOD_MS": 5}, on_connect=provision, on_reply=on_reply,
                      after_start=after_start, marker_pins="A0,A1,A2")
    return res, marks, sched["sent"]


def test_signed_commands_keep_their_verdicts(run):
    res, _, sent = run
    log = res.log
    run = [a for t, a in log.replies if t >= res.events["start"]]      # what the plan got
    acks = {a.nonce: a.result for a in run if a.get_type() == "SCOUT_COMMAND_ACK"}
    oks = {100, 103} | {110 + k for k in range(sum(1 for _, l, _ in sent if l == "ok") - 1)}
    assert {n: acks.get(n) for n in oks} == {n: 0 for n in oks}  # signed: taken
    assert acks.get(101) == CR_AUTH and acks.get(102) == CR_AUTH  # unsigned / wrong key
    assert list(acks).count(100) == 1  # the replay: dropped silently
    pv = [a for a in run if a.get_type() == "PARAM_VALUE"]
    # each PARAM_SET answered with the value in force (a run is on: unchanged), each read too
    assert sum(1 for p in pv if p.param_id == "VEL_TAU_MS") == sum(
        1 for _, l, _ in sent if l == "param")
    assert sum(1 for p in pv if p.param_id != "VEL_TAU_MS") == 3
    st = log.statuses[-1]
    assert (st.signing, st.rx_unsigned, st.rx_bad_sig, st.rx_replay) == (1, 1, 1, 1)
    assert st.rx_overflow == 0  # the burst: nothing lost in the UART ring


def test_no_overrun_from_boot(run):
    res, marks, _ = run
    st = res.log.statuses[-1]
    assert st.period_ms == 5 and st.overruns == 0, st
    assert not np.any(res.tel["flags"].astype(int) & FL_OVERRUN)
    assert res.done and res.ok


def test_checks_run_between_updates(run):
    """Every step of a check (marker PA2) lies between two control updates (PA0) and ends before
    the next one is due; the figures go to build/hil/signed_200hz.json."""
    res, marks, sent = run
    steps, upd = marks[2], marks[0]
    assert len(steps) >= 2 * sum(1 for _, l, _ in sent if l in ("ok", "param", "bad_sig"))
    rises = np.array(sorted(r for r, _ in upd))
    for r, w in steps:
        k = np.searchsorted(rises, r)
        assert k == 0 or rises[k - 1] + dict(upd)[rises[k - 1]] <= r  # not inside an update
        assert k == len(rises) or r + w <= rises[k]                    # over before the next
    # a replay is refused before any hashing (one short span); every other check is 4 steps
    # (half a compression each: key + header + payload + CRC + signature block is 2 blocks)
    long_steps = [st for st in steps if st[1] > 5000]
    # checks never overlap (one frame is held at a time), so the steps chunk into fours; only
    # the last check may be cut by the end of the recording (its frame came < 20 ms before)
    n_full = len(long_steps) // 4
    tail = long_steps[4 * n_full:]
    assert not tail or tail[0][0] > rises[-1] - 20e-3 * F_CPU
    checks = [long_steps[k:k + 4] for k in range(0, 4 * n_full, 4)]
    latency = [(c[-1][0] + c[-1][1] - c[0][0]) / F_CPU * 1e3 for c in checks]
    assert max(latency) < 20  # each four is one check (a misaligned four would span two)
    fig = {"what": "signature checks in steps during a 200 Hz line_traj run (simavr, 16 MHz)",
           "steps": len(steps), "checks": len(checks), "steps_per_check": 4,
           "step_cycles_max": max(w for _, w in steps),
           "update_cycles_max": max(w for _, w in upd),
           "check_latency_ms_median": round(float(np.median(latency)), 2),
           "check_latency_ms_max": round(max(latency), 2),
           "sig_cycles_last_check": int(res.log.statuses[-1].sig_cycles),
           "overruns_from_boot": int(res.log.statuses[-1].overruns)}
    out = REPO / "build" / "hil"
    out.mkdir(parents=True, exist_ok=True)
    (out / "signed_200hz.json").write_text(json.dumps(fig, indent=2) + "\n")
    print("\n" + json.dumps(fig))
    assert fig["step_cycles_max"] < 40_000  # half a compression (~26k) with interrupts

"""Seed corpus of the link fuzzer (firmware/fuzz/fuzz_link.c): valid MAVLink frames packed by
pymavlink with the generated dialect module, in the fuzzer's input format (a configuration byte,
then records: raw wire bytes, time steps, built frames, potentiometer values).

Deterministic: fixed key (the fuzzer's FUZZ_KEY), fixed signing timestamps, sequence numbers
counted here; the same module gives the same files byte for byte.

    python firmware/fuzz/make_seeds.py --module build/gen/mavlink/python/scout_mavlink.py \\
        --out firmware/fuzz/corpus
"""
from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

KEY = bytes(range(1, 33))        # FUZZ_KEY of fuzz_frames.c
T0 = 400_000_000_000             # FUZZ_T0: signing timestamps (10 us units since 2015)
START_POSE = [-0.6747, -2.4951, 2.3529, 0.6747, -2.4951, 2.3529]
POT_GAIN, POT_OFFSET = 1.2732395, [2.5, 4.5, 0.5]

# configuration byte (fuzz_link.c)
POWER_ON, WATCHDOG, RESET_PIN, BROWN_OUT = 0, 1, 2, 3
KEYED, PARAMS, SMALL_TX, EE_BUSY, WARM, ADC_LATE = 4, 8, 16, 32, 64, 128
# second configuration byte
KEY_DAMAGED, TS_SAVED, EE_FAIL, CYCLES, AUTO_ITEMS = 1, 2, 4, 8, 16
# built-frame selectors (fuzz_frames.c SELECT[])
SEL = {name: i for i, name in enumerate(
    ["HEARTBEAT", "SCOUT_COMMAND", "SCOUT_TRAJ_COUNT", "SCOUT_TRAJ_ITEM", "PARAM_SET",
     "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "SETUP_SIGNING", "PARAM_VALUE",
     "SCOUT_TRAJ_ACK", "COMMAND_LONG", "STATUSTEXT"])}
SIGNED, WRONG_KEY, REPLAY, V1, FROM_SELF = 1, 2, 4, 8, 16


def load(module: Path):
    spec = importlib.util.spec_from_file_location("scout_mavlink", module)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class Seed:
    def __init__(self, m, cfg=0, signed=False, link_id=1, cfg2=0):
        self.m = m
        self.out = bytearray([cfg, cfg2])
        self.mav = m.MAVLink(None, srcSystem=255, srcComponent=190)
        if signed:  # link id 1: a stream apart from the frames fuzz_frames.c signs (link 0)
            self.mav.signing.secret_key = KEY
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = T0 + 1
            self.mav.signing.sign_outgoing = True

    def raw(self, data: bytes) -> "Seed":
        for i in range(0, len(data), 128):
            chunk = data[i:i + 128]
            self.out += bytes([len(chunk) - 1]) + chunk
        return self

    def send(self, *msgs) -> "Seed":
        for msg in msgs:
            self.raw(msg.pack(self.mav))
            self.mav.seq = (self.mav.seq + 1) % 256
        return self

    def wait(self, ms: int) -> "Seed":
        while ms > 0:
            k = min(32, max(1, ms // 10))
            self.out.append(0x80 | (k - 1))
            ms -= 10 * k
        return self

    def stall(self, ms: int) -> "Seed":
        """The clock jumps ms (1..32) without the loop running: the next update is late."""
        self.out.append(0xA0 | (ms - 1))
        return self

    def built(self, flags: int, sel: str, payload: bytes) -> "Seed":
        self.out += bytes([0xC0 | flags, SEL[sel], len(payload)]) + payload
        return self

    def pots(self, angles) -> "Seed":
        sums = []
        for c, q in enumerate(angles):
            volts = POT_OFFSET[c % 3] + POT_GAIN * q
            sums.append(max(0, min(255, round(4 * volts * 1023 / 5.0 / 16))))
        self.out += bytes([0xE0]) + bytes(sums)
        return self

    def hb(self, n=1, every_ms=200) -> "Seed":
        for _ in range(n):
            self.send(self.m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
            self.wait(every_ms)
        return self


def items(n, dt=150, delta=(0.0, 0.1, -0.2, 0.0, 0.1, -0.2), ff=0):
    out = []
    for k in range(n):
        s = k / max(1, n - 1)
        q = [round((START_POSE[c] + s * delta[c]) * 1e4) for c in range(6)]
        out.append((k * dt, q, [ff] * 6))
    return out


def upload(seed: Seed, traj_id, its, ff_scale=0.0, order=None) -> Seed:
    m = seed.m
    seed.send(m.MAVLink_scout_traj_count_message(1, 1, traj_id, len(its), ff_scale)).wait(10)
    for k in order if order is not None else range(len(its)):
        t, q, ff = its[k]
        seed.send(m.MAVLink_scout_traj_item_message(1, 1, traj_id, k, t, q, ff)).wait(10)
    return seed


def seeds(m) -> dict[str, bytes]:
    cmd = m.MAVLink_scout_command_message
    out = {}

    def add(name, s: Seed):
        out[name] = bytes(s.out)

    add("boot-heartbeats", Seed(m).hb(6))
    add("boot-watchdog-warm", Seed(m, WATCHDOG | WARM).hb(3))
    add("boot-late-adc-detached", Seed(m, ADC_LATE | PARAMS).wait(100).send(
        cmd(1, 1, 5, 1, 0)).wait(50).send(cmd(1, 1, 6, 2, 0)).wait(50))
    add("params-list", Seed(m).send(m.MAVLink_param_request_list_message(1, 1)).wait(600))
    add("params-read", Seed(m, PARAMS).send(
        m.MAVLink_param_request_read_message(1, 1, b"HB_TIMEOUT_MS", -1),
        m.MAVLink_param_request_read_message(1, 1, b"", 42),
        m.MAVLink_param_request_read_message(1, 1, b"R3_K_SERVO", -1),
        m.MAVLink_param_request_read_message(1, 1, b"NOPE", -1)).wait(50))
    add("params-set", Seed(m, EE_BUSY).send(
        m.MAVLink_param_set_message(1, 1, b"TELEM_RATE_HZ", 5.0, 9),
        m.MAVLink_param_set_message(1, 1, b"L1_PULSE_MIN", 3000.0, 9),   # out of range
        m.MAVLink_param_set_message(1, 1, b"L2_Q_MIN", 0.5, 9),          # inconsistent
        m.MAVLink_param_set_message(1, 1, b"CTRL_PERIOD_MS", 20.5, 9),   # not integral
        m.MAVLink_param_set_message(1, 1, b"SYSID_THISMAV", 7.0, 9)).wait(2000))
    add("commands-all", Seed(m).hb(1).send(*[cmd(1, 1, c, 10 + c, 0) for c in range(0, 12)])
        .wait(300))
    add("command-retry", Seed(m).send(cmd(1, 1, 6, 5, 0), cmd(1, 1, 6, 5, 0),
                                      cmd(1, 1, 5, 6, 0)).wait(50))
    run = Seed(m).hb(1)
    upload(run, 3, items(5)).hb(1).send(cmd(1, 1, 1, 1, 3)).hb(5).send(cmd(1, 1, 3, 2, 0)).hb(1)
    run.send(cmd(1, 1, 4, 3, 0)).hb(6).send(cmd(1, 1, 2, 4, 0)).wait(100)
    add("upload-run-hold-resume-stop", run)
    ff = Seed(m, PARAMS).hb(1)
    upload(ff, 4, items(4, ff=5), ff_scale=0.01).hb(1).send(cmd(1, 1, 1, 1, 4)).hb(4)
    add("upload-ff-run", ff)
    lost = Seed(m).hb(1)
    upload(lost, 5, items(8, dt=400)).hb(1).send(cmd(1, 1, 1, 1, 5)).wait(1500).hb(2)
    lost.send(cmd(1, 1, 4, 2, 0)).hb(3)
    add("run-link-lost", lost)
    add("upload-reordered", upload(Seed(m), 6, items(6), order=[0, 2, 1, 1, 3, 5, 4, 5]).wait(800))
    add("upload-timeout", upload(Seed(m), 7, items(5), order=[0, 1]).wait(1400))
    bad = items(6)
    bad[3] = (bad[2][0], bad[3][1], bad[3][2])
    add("upload-bad-time", upload(Seed(m), 8, bad))
    lim = items(4)
    lim[2][1][4] = 31000
    add("upload-bad-limit", upload(Seed(m), 9, lim))
    add("upload-count-errors", Seed(m).send(
        m.MAVLink_scout_traj_count_message(1, 1, 1, 0, 0.0),
        m.MAVLink_scout_traj_count_message(1, 1, 1, 65, 0.0),
        m.MAVLink_scout_traj_count_message(1, 1, 1, 3, -1.0),
        m.MAVLink_scout_traj_count_message(1, 1, 2, 64, 1.0),
        m.MAVLink_scout_traj_count_message(1, 1, 3, 2, 0.0),
        m.MAVLink_scout_traj_item_message(1, 1, 77, 0, 0, [0] * 6, [0] * 6)).wait(50))
    far = Seed(m).hb(1)
    upload(far, 10, items(3)).pots([0.0] * 6).hb(1).send(cmd(1, 1, 1, 1, 10)).wait(50)
    add("start-far-from-waypoint", far)
    add("reboot", Seed(m, RESET_PIN).send(cmd(1, 1, 9, 1, 0)).wait(200))
    add("small-tx-room", Seed(m, SMALL_TX).send(m.MAVLink_param_request_list_message(1, 1))
        .hb(3))
    add("garbage-and-other-targets", Seed(m, BROWN_OUT).raw(bytes(range(256)))
        .send(cmd(2, 1, 5, 1, 0), cmd(1, 7, 5, 2, 0),
              m.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
              m.MAVLink_param_value_message(b"X", 1.0, 9, 1, 0)).wait(20))
    v1 = Seed(m)
    v1.raw(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(v1.mav, force_mavlink1=True))
    add("mavlink1-heartbeat", v1.wait(30))
    # signing
    prov = Seed(m)
    prov.send(m.MAVLink_setup_signing_message(1, 1, list(KEY), T0)).wait(300)
    signer = Seed(m, signed=True)
    signer.mav.seq = 1
    prov.out += signer.send(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)).wait(30) \
        .send(cmd(1, 1, 6, 1, 0)).wait(30).out[2:]
    add("sign-provision-then-signed", prov)
    keyed = Seed(m, KEYED, signed=True).hb(1)
    upload(keyed, 11, items(3)).hb(1).send(cmd(1, 1, 1, 1, 11)).hb(3)
    keyed.send(m.MAVLink_param_set_message(1, 1, b"TELEM_RATE_HZ", 10.0, 9)).wait(50)
    add("sign-keyed-signed-run", keyed)
    plain = Seed(m, KEYED).hb(1).send(cmd(1, 1, 6, 1, 0),
                                      m.MAVLink_scout_traj_count_message(1, 1, 2, 2, 0.0),
                                      m.MAVLink_param_set_message(1, 1, b"ACT_MODE", 1.0, 9),
                                      m.MAVLink_param_request_read_message(1, 1, b"ACT_MODE", -1)
                                      ).wait(50)
    add("sign-keyed-unsigned-refused", plain)
    rep = Seed(m, KEYED, signed=True)
    frame = cmd(1, 1, 6, 1, 0).pack(rep.mav)
    rep.raw(frame).wait(30).raw(frame).wait(30)
    wrong = Seed(m, signed=True)
    wrong.mav.signing.secret_key = bytes(32 * [7])
    wrong.mav.signing.timestamp = T0 + 50
    rep.out += wrong.send(cmd(1, 1, 5, 2, 0)).wait(30).out[2:]
    add("sign-keyed-replay-wrong-key", rep)
    change = Seed(m, KEYED, signed=True)
    change.send(m.MAVLink_setup_signing_message(1, 1, [0] * 32, 0)).wait(300)
    change.send(m.MAVLink_setup_signing_message(1, 1, list(range(32)), 0)).wait(300)
    add("sign-keyed-disable", change)
    # frames built by the fuzzer itself (valid CRC and signature around a payload)
    plain_mav = m.MAVLink(None, srcSystem=255, srcComponent=190)

    def payload(msg):
        return msg.pack(plain_mav)[10:-2]  # MAVLink 2 payload, trailing zeros cut as on the wire

    hb = payload(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    b = Seed(m, KEYED)
    b.built(SIGNED, "HEARTBEAT", hb).wait(20)
    b.built(SIGNED, "SCOUT_COMMAND", payload(cmd(1, 1, 6, 1, 0))).wait(20)
    b.built(SIGNED | REPLAY, "SCOUT_COMMAND", payload(cmd(1, 1, 5, 2, 0))).wait(20)
    b.built(SIGNED | WRONG_KEY, "SCOUT_COMMAND", payload(cmd(1, 1, 5, 3, 0))).wait(20)
    b.built(SIGNED, "SCOUT_COMMAND", payload(cmd(1, 1, 5, 4, 0))).wait(20)
    b.built(SIGNED, "SCOUT_TRAJ_COUNT",
            payload(m.MAVLink_scout_traj_count_message(1, 1, 12, 2, 0.0))).wait(20)
    for k, (t, q, f) in enumerate(items(2)):
        b.built(SIGNED, "SCOUT_TRAJ_ITEM",
                payload(m.MAVLink_scout_traj_item_message(1, 1, 12, k, t, q, f))).wait(20)
    b.built(SIGNED, "HEARTBEAT", hb).built(SIGNED, "SCOUT_COMMAND", payload(cmd(1, 1, 1, 5, 12)))
    b.wait(300)
    b.built(SIGNED, "PARAM_SET",
            payload(m.MAVLink_param_set_message(1, 1, b"WP_HANDOFF", 2.0, 9))).wait(20)
    b.built(0, "PARAM_REQUEST_READ",
            payload(m.MAVLink_param_request_read_message(1, 1, b"WP_HANDOFF", -1))).wait(20)
    b.built(FROM_SELF | SIGNED, "HEARTBEAT", hb).wait(20)
    b.built(V1, "HEARTBEAT", hb).wait(20)
    b.built(SIGNED, "SETUP_SIGNING",
            payload(m.MAVLink_setup_signing_message(1, 1, list(KEY[::-1]), T0 + 99))).wait(300)
    add("built-frames-keyed", b)
    add("sign-key-records-damaged", Seed(m, 0, signed=True, cfg2=KEY_DAMAGED).hb(1).send(
        cmd(1, 1, 6, 1, 0), m.MAVLink_setup_signing_message(1, 1, list(KEY), T0)).wait(300))
    old = Seed(m, KEYED, signed=True, cfg2=TS_SAVED)  # frames at T0 + 1.. are older than saved
    old.send(cmd(1, 1, 6, 1, 0)).wait(30)
    old.mav.signing.timestamp = T0 + 600
    old.send(cmd(1, 1, 6, 2, 0)).wait(30)
    add("sign-saved-timestamp-floor", old)
    add("eeprom-lost-writes", Seed(m, cfg2=EE_FAIL).send(
        m.MAVLink_param_set_message(1, 1, b"VEL_TAU_MS", 30.0, 9)).wait(1500))
    slow = Seed(m, cfg2=CYCLES).hb(1)
    upload(slow, 13, items(4)).hb(1).send(cmd(1, 1, 1, 1, 13))
    slow.wait(60).stall(30).wait(60).stall(32).stall(32).wait(100).hb(1)
    slow.send(cmd(1, 1, 8, 2, 0)).wait(1100)
    add("overruns-and-stalls", slow)
    # full uploads answered by the fuzzer's automatic host; COUNT and START built there (so
    # that mutated counts and ids keep a valid CRC and signature)
    full = Seed(m, cfg2=AUTO_ITEMS).hb(1)
    full.built(0, "SCOUT_TRAJ_COUNT",
               payload(m.MAVLink_scout_traj_count_message(1, 1, 14, 64, 0.0))).wait(300).hb(1)
    full.built(0, "SCOUT_COMMAND", payload(cmd(1, 1, 1, 1, 14))).hb(4)
    add("upload-64-auto-run", full)
    fullk = Seed(m, KEYED, cfg2=AUTO_ITEMS)
    fullk.built(SIGNED, "HEARTBEAT", hb).built(SIGNED, "SCOUT_TRAJ_COUNT", payload(
        m.MAVLink_scout_traj_count_message(1, 1, 15, 64, 0.0))).wait(200)
    fullk.built(SIGNED, "HEARTBEAT", hb).wait(200).built(SIGNED, "HEARTBEAT", hb)
    fullk.built(SIGNED, "SCOUT_COMMAND", payload(cmd(1, 1, 1, 1, 15))).wait(200)
    fullk.built(SIGNED, "HEARTBEAT", hb).wait(200)
    add("sign-upload-64-auto-run", fullk)
    # resynchronisation after a damaged frame (link.c): the bytes it took are scanned again
    def framed(seed, msg):
        data = bytearray(msg.pack(seed.mav))
        seed.mav.seq = (seed.mav.seq + 1) % 256
        return data

    rs = Seed(m).hb(1)
    a = framed(rs, cmd(1, 1, 5, 21, 0))
    b = framed(rs, cmd(1, 1, 5, 22, 0))
    c = framed(rs, cmd(1, 1, 5, 23, 0))
    d = framed(rs, cmd(1, 1, 5, 24, 0))
    del b[12]                                    # a byte lost: b takes c's start byte
    c[1] = 43                                    # a length over the limit
    dup = bytearray(d)
    dup.insert(5, dup[5])                        # a byte doubled
    rs.raw(bytes(a + b + c + dup + d)).wait(30)
    add("resync-dropped-doubled-long", rs)
    rl = Seed(m).hb(1)
    hb = framed(rl, m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    hb[1] = 40                                   # takes the frames behind it
    flag = framed(rl, m.MAVLink_param_request_read_message(1, 1, b"ACT_MODE", -1))
    flag[2] |= 1                                 # made to look signed: waits for 13 more
    rl.raw(bytes(hb) + bytes(framed(rl, cmd(1, 1, 5, 31, 0)))
           + bytes(framed(rl, m.MAVLink_param_request_read_message(1, 1, b"", 3))))
    rl.raw(bytes(flag) + bytes(framed(rl, cmd(1, 1, 5, 32, 0)))
           + bytes(framed(rl, cmd(1, 1, 5, 33, 0)))).wait(50)
    rl.raw(bytes([0xFD, 5, 0, 0, 0, 1, 1, 0, 0, 0] * 6)).send(cmd(1, 1, 5, 34, 0)).wait(30)
    add("resync-length-raised-flagged", rl)
    # keyed: a signed command inside a damaged frame's span, with bytes after it (dropped)
    rk = Seed(m, KEYED, signed=True)
    rk.send(m.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)).wait(20)
    text = bytearray(m.MAVLink_statustext_message(6, b"x", 0, 0).pack(plain_mav))
    text[1] = 42
    inner = framed(rk, cmd(1, 1, 6, 41, 0))
    rk.raw(bytes(text) + bytes(inner) + bytes(framed(rk, cmd(1, 1, 5, 42, 0)))).wait(100)
    rk.send(cmd(1, 1, 5, 43, 0)).wait(50)
    add("resync-keyed-signed-inside", rk)
    ru = Seed(m).hb(1)
    its = items(4)
    ru.send(m.MAVLink_scout_traj_count_message(1, 1, 16, len(its), 0.0)).wait(10)
    for k, (t, q, f) in enumerate(its):
        it = framed(ru, m.MAVLink_scout_traj_item_message(1, 1, 16, k, t, q, f))
        bad = bytearray(it)
        bad[3 + k] ^= 0x20                       # each item damaged once, then sent again
        ru.raw(bytes(bad) + bytes(it)).wait(10)
    ru.hb(1).send(cmd(1, 1, 1, 1, 16)).hb(2)
    add("resync-upload-damaged-items", ru)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--module", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args(argv)
    m = load(args.module)
    args.out.mkdir(parents=True, exist_ok=True)
    made = seeds(m)
    for old in args.out.glob("*.bin"):
        if old.stem not in made:
            old.unlink()
    for name, data in made.items():
        (args.out / f"{name}.bin").write_bytes(data)
    print(f"{len(made)} seeds, {sum(map(len, made.values()))} bytes -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

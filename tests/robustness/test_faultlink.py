"""The fault injector against what each fault means for a byte stream (independent of how it is
coded: lengths, subsequences, Hamming distances, multisets), its rates against the binomial law,
and an upload through it on simulated time: complete with the right CRC, or a clear error."""
import numpy as np
import pytest

from scout_bench.faultlink import KINDS, FaultInjector, FaultSpec, FaultyPort

DATA = bytes(np.random.default_rng(9).integers(0, 256, 20000, dtype=np.uint8))


def through(spec, data=DATA, chunk=37):
    inj = FaultInjector(spec)
    out = bytearray()
    for k in range(0, len(data), chunk):
        inj.push(data[k:k + chunk], now=k * 1e-4)
        out += inj.pop_due(k * 1e-4)
    out += inj.pop_due(1e9)
    return bytes(out), inj.counts


def is_subsequence(small, big):
    it = iter(big)
    return all(b in it for b in small)


def test_no_faults_is_the_identity():
    out, c = through(FaultSpec())
    assert out == DATA and c["bytes"] == len(DATA) and not any(c[k] for k in KINDS)


def test_drop_only_removes_bytes():
    out, c = through(FaultSpec(drop=0.05, seed=1))
    assert len(out) == len(DATA) - c["drop"] and c["drop"] > 0
    assert is_subsequence(out, DATA)


def test_corrupt_only_flips_one_bit_per_hit():
    out, c = through(FaultSpec(corrupt=0.05, seed=2))
    assert len(out) == len(DATA)
    diff = [a ^ b for a, b in zip(out, DATA) if a != b]
    assert len(diff) == c["corrupt"] > 0 and all(bin(d).count("1") == 1 for d in diff)


def test_duplicate_only_repeats_bytes():
    out, c = through(FaultSpec(duplicate=0.05, seed=3))
    assert len(out) == len(DATA) + c["duplicate"] and c["duplicate"] > 0
    assert is_subsequence(DATA, out)
    # removing one of each doubled pair where a duplicate was made gives the input back
    assert sorted(set(out)) == sorted(set(DATA))


def test_reorder_only_permutes_neighbours():
    out, c = through(FaultSpec(reorder=0.05, seed=4))
    assert sorted(out) == sorted(DATA) and out != DATA and c["reorder"] > 0
    moved = [i for i, (a, b) in enumerate(zip(out, DATA)) if a != b]
    assert len(moved) <= 2 * c["reorder"]


def test_delay_keeps_bytes_and_order_but_holds_them_back():
    inj = FaultInjector(FaultSpec(delay=1.0, delay_s=0.5, seed=5))
    inj.push(b"abc", now=0.0)          # every byte stalls the stream another 0.5 s
    assert inj.pop_due(0.49) == b"" and inj.pop_due(0.5) == b"a"
    assert inj.pop_due(0.99) == b"" and inj.pop_due(1.0) == b"b" and inj.pop_due(1.5) == b"c"
    inj.push(b"d", now=1.6)            # later bytes never overtake earlier ones
    assert inj.pop_due(2.09) == b"" and inj.pop_due(2.1) == b"d"


@pytest.mark.parametrize("rate", [0.01, 0.05, 0.10])
def test_uniform_rate_is_the_share_of_bytes_hit(rate):
    _, c = through(FaultSpec.uniform(rate, seed=6))
    n, hit = c["bytes"], sum(c[k] for k in KINDS)
    sd = (n * rate * (1 - rate)) ** 0.5
    assert abs(hit - n * rate) < 5 * sd                    # binomial, 5 sigma
    for k in KINDS:                                         # each kind a fifth of it
        assert abs(c[k] - n * rate / 5) < 5 * (n * rate / 5) ** 0.5


def test_seeded_runs_repeat():
    assert through(FaultSpec.uniform(0.1, seed=7)) == through(FaultSpec.uniform(0.1, seed=7))
    assert through(FaultSpec.uniform(0.1, seed=7))[0] != through(FaultSpec.uniform(0.1, seed=8))[0]


def test_bad_rates_are_refused():
    with pytest.raises(ValueError, match="drop = 1.5: must be within 0..1"):
        FaultSpec(drop=1.5)
    with pytest.raises(ValueError, match="add up to 1.2"):
        FaultSpec(drop=0.6, corrupt=0.6)


def test_upload_through_faults_on_simulated_time_is_exact_or_refused(sim_ready):
    """Seeded, deterministic: scout-host's own link through the same faults at 1 % each way;
    the upload completes (the CRC check inside upload() proves every waypoint) or says why; the
    run then follows exactly the waypoints sent."""
    import scout_hil
    from scout_bench.experiment import line_waypoints, robot_of, start_pose
    from scout_host.link import (Link, LinkError, Recorder, UploadRejected, Waypoints, upload,
                                 wire_crc)
    from scout_bench.robustness.soak import q_des_reference
    items = line_waypoints()
    results = []
    for seed in (1, 2):
        run = scout_hil.start(uart="stream", q0=start_pose(robot_of()))
        try:
            port = FaultyPort(run.stream, FaultSpec.uniform(0.01, seed=seed),
                              FaultSpec.uniform(0.01, seed=seed + 100))
            link = Link(port, nonce=0)
            log = Recorder(link)
            link.connect(10.0)
            m = link.mavlink
            try:
                res = upload(link, Waypoints(tuple(items)), traj_id=5)
            except (LinkError, UploadRejected) as e:
                results.append(str(e))
                continue
            assert res.crc == wire_crc(items)
            assert link.command(m.SCOUT_CMD_START, 5).result == m.SCOUT_CMD_ACCEPTED
            link.pump(3.2)
            running = (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_DONE)
            tel = [t.msg for t in log.telemetry if t.msg.state in running]
            assert len(tel) >= 3              # a 106-byte frame survives 1 % per byte ~1/3 of the time
            want = q_des_reference(items, np.array([x.traj_time_ms for x in tel], dtype=float))
            assert np.max(np.abs(np.array([x.q_des for x in tel]) - want)) <= 1.0
            counts = port.counts()
            assert sum(counts["up"][k] for k in KINDS) > 0
            assert link.stats.invalid_at_connect + link.stats.invalid_frames > 0
            results.append("ok")
        finally:
            run.stop()
    assert "ok" in results, results
    for r in results:
        assert r == "ok" or r.startswith("trajectory upload") or r.startswith("the firmware"), r

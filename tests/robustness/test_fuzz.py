"""The link fuzzer (firmware/fuzz): a 30 s smoke run through `make fuzz` (which installs clang
when missing) with no crash, the committed seed corpus equal to a fresh generation, and the seeds
driving the firmware where they say (traced output decoded with pymavlink)."""
import json
import os
import subprocess
import sys

import pytest

from buildlock import locked_run
from fwtest import BUILD, GEN, ROOT

SMOKE_SECONDS = int(os.environ.get("SCOUT_FUZZ_SMOKE_SECONDS", "30"))
SEEDS = ROOT / "firmware" / "fuzz" / "corpus"


def make_cmd():
    """`make` with the fuzz rules: the top Makefile once it includes firmware/fuzz/fuzz.mk."""
    top = (ROOT / "Makefile").read_text()
    extra = [] if "firmware/fuzz/fuzz.mk" in top else ["-f", "Makefile", "-f",
                                                        "firmware/fuzz/fuzz.mk"]
    return ["make", "-s", "-C", str(ROOT), *extra]


@pytest.fixture(scope="module")
def fuzz_bin(firmware_build):
    proc = locked_run(make_cmd() + ["fuzz-build"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return BUILD / "fuzz" / "fuzz_link"


def test_seed_corpus_is_current(mav, tmp_path):
    out = tmp_path / "seeds"
    subprocess.run([sys.executable, str(ROOT / "firmware" / "fuzz" / "make_seeds.py"),
                    "--module", str(GEN / "mavlink" / "python" / "scout_mavlink.py"),
                    "--out", str(out)], check=True, capture_output=True)
    fresh = {p.name: p.read_bytes() for p in out.iterdir()}
    committed = {p.name: p.read_bytes() for p in SEEDS.iterdir()}
    assert fresh == committed, "firmware/fuzz/corpus is stale: run `make fuzz-seeds`"
    assert len(committed) >= 20 and all(len(v) < 2048 for v in committed.values())


def trace(fuzz_bin, mav, seed, tmp_path):
    out = tmp_path / f"{seed}.out"
    proc = subprocess.run([str(fuzz_bin), str(SEEDS / f"{seed}.bin")], capture_output=True,
                          text=True, env=dict(os.environ, FUZZ_LINK_TRACE=str(out)))
    assert proc.returncode == 0, proc.stderr[-3000:]
    rx = mav.MAVLink(None)
    rx.robust_parsing = True
    msgs = rx.parse_buffer(out.read_bytes()) or []
    assert "BAD_DATA" not in {m.get_type() for m in msgs}
    return msgs


def acks(msgs):
    return [(m.command, m.result, m.state) for m in msgs if m.get_type() == "SCOUT_COMMAND_ACK"]


def test_seeds_reach_what_they_name(fuzz_bin, mav, tmp_path):
    # a signed upload and run with a provisioned key: the run starts
    msgs = trace(fuzz_bin, mav, "sign-keyed-signed-run", tmp_path)
    assert (1, 0, 3) in acks(msgs)
    # unsigned while keyed: refused with the reasons
    msgs = trace(fuzz_bin, mav, "sign-keyed-unsigned-refused", tmp_path)
    assert (6, 8, 2) in acks(msgs)
    assert any(m.get_type() == "SCOUT_TRAJ_ACK" and m.result == 9 for m in msgs)
    # run, hold, resume, stop (unsigned, no key)
    msgs = trace(fuzz_bin, mav, "upload-run-hold-resume-stop", tmp_path)
    assert [a for a in acks(msgs) if a[1] == 0][:4] == [(1, 0, 3), (3, 0, 4), (4, 0, 3), (2, 0, 2)]
    # host heartbeat lost during a run
    msgs = trace(fuzz_bin, mav, "run-link-lost", tmp_path)
    assert any(m.get_type() == "STATUSTEXT" and "lost" in m.text for m in msgs)
    # frames built by the fuzzer: signed ones taken, the wrongly signed one refused
    msgs = trace(fuzz_bin, mav, "built-frames-keyed", tmp_path)
    assert (6, 0, 1) in acks(msgs) and (5, 8, 1) in acks(msgs) and (1, 0, 3) in acks(msgs)


def test_fuzz_smoke_no_crash(fuzz_bin, tmp_path):
    report = BUILD / "robustness" / "fuzz-smoke"
    # what `make fuzz` builds (the coverage build), built first under the tests' make lock
    # (tests/buildlock.py), so that the 30 s run itself builds nothing and holds no lock
    pre = locked_run(make_cmd() + [str((BUILD / "fuzz" / "fuzz_link_cov").relative_to(ROOT))],
                     capture_output=True, text=True)
    assert pre.returncode == 0, pre.stdout + pre.stderr
    cmd = make_cmd() + ["fuzz", f"FUZZ_SECONDS={SMOKE_SECONDS}", f"FUZZ_REPORT={report}",
                        f"FUZZ_CORPUS={tmp_path / 'corpus'}",
                        f"FUZZ_ARTIFACTS={tmp_path / 'artifacts'}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=SMOKE_SECONDS + 300)
    fig = json.loads(report.with_suffix(".json").read_text())
    assert fig["crashes"] == 0 and fig["leaks"] == 0 and fig["timeouts"] == 0 and \
        fig["ooms"] == 0, (fig["artifacts"], proc.stdout[-3000:])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert fig["executions"] > 20 * SMOKE_SECONDS
    assert fig["coverage_edges"] >= fig["seed_coverage_edges"] > 500

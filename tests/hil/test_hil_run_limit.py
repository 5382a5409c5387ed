"""The bridge lets simavr run many instructions per call (--run-cycle-limit, default 10^6; simavr's
own default is 1): a speed setting that must change no timing at all. Reference: the same run
with one instruction per call, every reply (servo edges to the cycle, UART bytes, resets, marker
edges) compared byte for byte, through a watchdog reset in mid-motion (simavr puts the limit
back to 1 at every reset; the bridge sets it again)."""
from scout_bench import experiment as ex


def _replies(elf, bridge_exe, limit):
    log = bytearray()
    kw = {} if limit is None else {"run_cycle_limit": limit}
    r = ex.run_line(elf, case="both", payload=0.3, settle=0.1, reset_at=1.0, bridge=bridge_exe,
                    params={"CTRL_PERIOD_MS": 5}, log=log, **kw)
    return bytes(log), r


def test_many_instructions_per_call_change_no_cycle(elf_200hz, bridge_exe):
    fast, rf = _replies(elf_200hz, bridge_exe, None)
    exact, re_ = _replies(elf_200hz, bridge_exe, 1)
    assert rf.events["resets"] and rf.events["resets"] == re_.events["resets"]
    assert len(fast) == len(exact) > 100_000
    assert fast == exact

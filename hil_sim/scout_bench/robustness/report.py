"""The robustness table: one row per check (load held, faults injected, inputs tried, what was
lost, and whether that is as required), from the sections' results."""
from __future__ import annotations

Q_DES_TOL = 1.0            # counts of 1e-4 rad: the firmware's float interpolation vs ours
UPLOAD_GOAL_S = 30.0       # the longest an upload may take up to ALL_UPLOADS_UP_TO of bytes hit
ALL_UPLOADS_UP_TO = 0.05   # (beyond, an upload may fail, saying what it measured of the link)
RAMP_STEP_MAX_US = 127.5   # the most a pulse moves from one 20 ms frame to the next (speed 255)


def _row(test, load, faults, inputs, lost, ok, note=""):
    return {"test": test, "load": load, "faults": faults, "inputs": inputs, "lost": lost,
            "ok": bool(ok), "note": note}


def _counters(c: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in c.items() if v)


def garbage_row(g: dict) -> dict:
    ok = (not g["resets_bridge"] and not g["resets_seen_by_host"] and g["crc_mismatch"] == 0
          and g["q_des_err_max"] <= Q_DES_TOL and g["hb_gap_max_s"] <= 1.2 and not g["stuck"]
          and g["counters"]["rx_bad"] + g["counters"]["rx_overflow"] > 0)
    return _row(
        "garbage on the wire",
        f"{g['cycles']} trajectories there and back, {g['sim_s']:.0f} s simulated",
        f"{g['random_bytes']} random bytes at {100 * g['share_of_wire']:.0f} % of the wire, "
        f"{g['flipped_frames']} host frames sent bit-flipped first",
        f"{g['random_bytes']} B + {g['flipped_frames']} frames",
        f"resets {len(g['resets_bridge'])}; corrupted waypoints taken 0 of {g['q_des_checked']} "
        f"telemetry checked (max q_des deviation {g['q_des_err_max']:.2f} e-4 rad, CRC "
        f"mismatches {g['crc_mismatch']}); uploads failed {len(g['uploads_failed'])}; holds on "
        f"heartbeat loss {g['holds_link']} (resumed); START refused for lost heartbeats "
        f"{g.get('start_refused_link', 0)} (retried); control overruns "
        f"{g['counters']['overruns']}; firmware heartbeat gap max {g['hb_gap_max_s']} s",
        ok, f"firmware counted: {_counters(g['counters'])}")


def fault_rows(f: dict) -> list:
    rows = []
    for r in f["rows"]:
        run = r.get("run") or {}
        clear = all(isinstance(x, str) and x for x in r["failed"])
        q_ok = run.get("q_des_err_max") is None or run["q_des_err_max"] <= Q_DES_TOL
        # up to 5 % of bytes hit every upload completes within 30 s; beyond, each completes or
        # fails saying why: the robustness goals
        longest = max(r["upload_s"]) if r["upload_s"] else None
        all_in_time = r["ok"] == r["trials"] and (longest is None or longest <= UPLOAD_GOAL_S)
        ok = clear and q_ok and (r["rate"] > ALL_UPLOADS_UP_TO or all_in_time)
        link = r.get("link", {})
        up = r.get("upload_s_median")
        rows.append(_row(
            f"fault-injecting link, {100 * r['rate']:g} % of bytes",
            f"{r['trials']} uploads of 40 waypoints (pace 1, load {r['load_avg_1min']})",
            ", ".join(f"{k} {r['faults']['up'][k] + r['faults']['down'][k]}"
                      for k in ("drop", "corrupt", "duplicate", "reorder", "delay")),
            f"{r['faults']['up']['bytes']} B up, {r['faults']['down']['bytes']} B down",
            f"uploads OK {r['ok']}/{r['trials']} (CRC equal), median {up if up is None else round(up, 3)} s, "
            f"longest {longest} s; "
            f"failed with a clear error {len(r['failed'])}; telemetry "
            f"{run.get('telemetry', '-')}/{run.get('telemetry_expected', '-')} in the check run",
            ok, f"host link: retries {link.get('retries')}, invalid frames "
                f"{link.get('invalid_frames')}, lost frames {link.get('lost_frames')}, RTT median "
                f"{link.get('rtt_ms_median')} ms"))
    return rows


def resets_row(r: dict) -> dict:
    per = r["resets"]
    jumps = [x["pulse_jump_us_max"] for x in per if x["pulse_jump_us_max"] is not None]
    gaps = [x["pulse_gap_ms_max"] for x in per if x["pulse_gap_ms_max"] is not None]
    holding = sum(x["came_back_holding"] for x in per)
    ok = (per and holding == len(per) and r["resets_detected_by_host"] == len(per) and jumps
          and max(jumps) <= RAMP_STEP_MAX_US + 0.5 and not r["stuck"])
    kinds = {k: sum(x["kind"] == k for x in per) for k in ("pin", "watchdog")}
    return _row(
        "random resets", f"{r['cycles']} trajectories, {r['sim_s']:.0f} s simulated",
        f"{len(per)} resets at seeded instants of runs ({kinds['pin']} pin, "
        f"{kinds['watchdog']} watchdog), {sum(x['runt_pulses'] for x in per)} cut a pulse",
        f"{len(per)} resets",
        f"came back holding {holding}/{len(per)}; detected by the host {r['resets_detected_by_host']}; "
        f"pulse width change across a reset max {max(jumps) if jumps else None} us, "
        f"{sum(j > 1.0 for j in jumps)} above 1 us (within one ramp step, <= {RAMP_STEP_MAX_US} us; "
        f"largest step in normal motion {r['normal_pulse_step_us_max']} us); runs lost to the reset {r['interrupted_by_reset']} "
        f"(re-uploaded; moves back to start {r['approaches']})",
        ok, f"longest interval without a pulse across a reset: {max(gaps) if gaps else None} ms "
            "(each reset kind's own cost: the table \"What each reset costs\")")


def reset_cost_row(r: dict) -> dict:
    rows = r["rows"]
    bad = [f"{x['board']} {x['kind']} ({x['load']}): cause {x['reset_cause']} warm {x['warm']}"
           for x in rows if not x["ok"]]
    worst = {b: max((x["gap_ms_max"] or 0 for x in rows if x["board"] == b), default=None)
             for b in ("direct", "stock")}
    return _row(
        "what a reset costs", f"{len(rows)} runs: holding at line_traj's start, one reset each",
        ", ".join(sorted({x["kind"] for x in rows})) + " on the direct and the stock board",
        f"{len(rows)} resets",
        ("; ".join(bad) + "; " if bad else "each reported its cause as expected; ")
        + f"longest time without a pulse: direct {worst['direct']} ms, stock {worst['stock']} ms",
        not bad, "per kind: the table 'What each reset costs' below")


def long_row(r: dict) -> dict:
    from .longrun import verdict
    bad = verdict(r)
    return _row(
        "long run", f"{r['cycles']} trajectories, {r['sim_s']:.0f} s simulated of "
                    f"{r['sim_seconds_asked']:.0f} asked (wall {r['wall_s']:.0f} s)",
        "none", f"{r['telemetry']} telemetry frames",
        "; ".join(bad) if bad else
        f"nothing: stack high-water {r['stack_free_min']} B free, growth after the first cycle "
        f"{r['stack_growth_after_first_cycle']} B (lows {r['stack_lows']}; bound the deepest "
        f"interrupt handler in the ELF, {r['stack_jitter_b']} B); telemetry gap max {r['tel_gap_max_s']} s "
        f"(bound {r['tel_gap_bound_s']}); heartbeat gap max {r['hb_gap_max_s']} s; "
        f"{r['cycles_done']}/{r['cycles']} cycles DONE", not bad)


def bad_inputs_row(b: dict) -> dict:
    wrong = {k: v for k, v in b["cases"].items() if v}
    return _row(
        "bad inputs", "offline and on the simulated firmware", "-",
        f"{len(b['cases'])} cases ({', '.join(b['categories'])})",
        (f"not as catalogued: {wrong}; " if wrong else "each gave its catalogued error, wrote "
         "nothing; ") + f"parameters changed {b['params_changed'] or 'none'}",
        not wrong and not b["params_changed"])


def fuzz_row(f: dict) -> dict:
    tot = (f.get("source_coverage") or {}).get("total", {}).get("lines")
    lines = f", line coverage {100 * tot['covered'] / tot['count']:.1f} %" if tot and tot["count"] else ""
    return _row("fuzzing (libFuzzer, ASan+UBSan)", f"{f.get('seconds')} s",
                "coverage-guided mutations of frames", f"{f.get('executions')} executions",
                f"crashes {f.get('crashes')}, leaks {f.get('leaks')}, timeouts {f.get('timeouts')}",
                f.get("crashes") == 0 and f.get("leaks") == 0,
                f"coverage edges {f.get('coverage_edges')}{lines}")


def signing_row(s: dict) -> dict:
    return _row("signed commands", "signed upload + run on the ATmega2560 (simavr)",
                "unsigned, wrong key, replay", f"{s['checks']} signature checks",
                f"refused {s['refused']}; overruns {s['overruns']}", s["overruns"] == 0,
                f"verify cost median {s['cycles_median']} cycles ({s['ms_max']} ms max)")


def table_rows(res: dict) -> list:
    """The rows of the sections present, in the report's order (faults: one row per rate)."""
    makers = [("fuzz", fuzz_row), ("signing", signing_row), ("garbage", garbage_row),
              ("faults", fault_rows), ("resets", resets_row), ("reset_cost", reset_cost_row),
              ("long", long_row),
              ("bad_inputs", bad_inputs_row)]
    rows = []
    for key, make in makers:
        if key in res:
            made = make(res[key])
            for row in made if isinstance(made, list) else [made]:
                if res[key].get("reused"):
                    row["note"] = f"{row['note']} ({res[key]['reused']})".strip()
                rows.append(row)
    return rows


def markdown(res: dict) -> str:
    L = ["# Robustness (`make robustness`)", "",
         f"Run {res['started']}, load average {res['load_avg_start']} at the start, "
         f"{res['load_avg_end']} at the end (2 cores; wall-clock figures are noisy under load). "
         "All on the real firmware ELF in simavr unless the row says otherwise.", "",
         "| test | load held | faults injected | inputs tried | what was lost | as required | notes |",
         "|---|---|---|---|---|---|---|"]
    for r in res["table"]:
        L.append(f"| {r['test']} | {r['load']} | {r['faults']} | {r['inputs']} | {r['lost']} | "
                 f"{'yes' if r['ok'] else 'NO'} | {r['note']} |")
    if "faults" in res:
        L += ["", "## Upload through the fault-injecting link", "",
              "| error rate (bytes, each direction) | success | median upload s | longest upload s "
              "| retries (all) |",
              "|---|---|---|---|---|"]
        for r in res["faults"]["rows"]:
            L.append(f"| {100 * r['rate']:g} % | {r['ok']}/{r['trials']} | "
                     f"{r['upload_s_median']} | {max(r['upload_s']) if r['upload_s'] else None} | "
                     f"{r.get('link', {}).get('retries')} |")
        L += ["", "Failures say why (first of each rate): "] + [
            f"- {100 * r['rate']:g} %: {r['failed'][0]}" for r in res["faults"]["rows"] if r["failed"]]
    if "reset_cost" in res:
        L += ["", "## What each reset costs", "",
              f"Holding line_traj's start pose; the reset at t = {res['reset_cost']['t_reset_s']} s "
              "(\"port-open\": scout-host's link opening the port, auto-reset on, real time). "
              "First pulse: from the reset until every held servo pulses again; gap: the longest "
              "a servo went without a pulse; drop: the end effectors' fall below where they were.",
              "", "| board | reset | load | cause reported | warm resume | first pulse ms | "
              "gap ms | drop mm | settled off mm | as expected |", "|---|---|---|---|---|---|---|---|---|---|"]
        for x in res["reset_cost"]["rows"]:
            L.append(f"| {x['board']} | {x['kind']} | {x['load']} | {x['cause_text']} | "
                     f"{'yes' if x['warm'] else 'no'} | {x['first_pulse_ms']} | {x['gap_ms_max']} | "
                     f"{x['drop_mm']} | {x['settled_offset_mm']} | {'yes' if x['ok'] else 'NO'} |")
    return "\n".join(L) + "\n"

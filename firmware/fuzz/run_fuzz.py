"""Run the link fuzzer (build/fuzz/fuzz_link, libFuzzer) for a set time and write the figure:
executions, coverage (edges and features as libFuzzer counts them), corpus, crashes.

    python firmware/fuzz/run_fuzz.py --bin build/fuzz/fuzz_link --seconds 600 \\
        --seeds firmware/fuzz/corpus --corpus build/fuzz/corpus \\
        --artifacts build/fuzz/artifacts --report build/robustness/fuzz

Writes REPORT.json and REPORT.md; exits 1 when the fuzzer found a crash (the input is in the
artifacts directory: replay it with `build/fuzz/fuzz_link FILE`). Standard library only.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import time
from pathlib import Path

STATUS = re.compile(r"#(\d+)\s+(INITED|DONE|NEW|REDUCE|pulse|RELOAD)\s+cov: (\d+) ft: (\d+)"
                    r"(?: corp: (\d+)/(\d+)(b|Kb|Mb))?.*?(?:exec/s: (\d+))?")
FORK = re.compile(r"#(\d+): cov: (\d+) ft: (\d+) corp: (\d+) exec/s: (\d+) "
                  r"oom/timeout/crash: (\d+)/(\d+)/(\d+) time: (\d+)s")
STAT = re.compile(r"stat::(\w+):\s+(\d+)")
KINDS = ("crash-", "leak-", "timeout-", "oom-")


def scale(n: str, unit: str) -> int:
    return int(n) * {"b": 1, "Kb": 1024, "Mb": 1 << 20}[unit]


def parse(text: str) -> dict:
    out: dict = {}
    for line in text.splitlines():
        m = STATUS.search(line)
        if m:
            rec = {"execs": int(m.group(1)), "cov": int(m.group(3)), "ft": int(m.group(4))}
            if m.group(5):
                rec["corpus_units"] = int(m.group(5))
                rec["corpus_bytes"] = scale(m.group(6), m.group(7))
            if m.group(2) == "INITED" and "inited" not in out:
                out["inited"] = rec
            out["last"] = rec
            continue
        m = FORK.search(line)
        if m:
            out["last"] = {"execs": int(m.group(1)), "cov": int(m.group(2)),
                           "ft": int(m.group(3)), "corpus_units": int(m.group(4)),
                           "crashes_fork": int(m.group(8)), "timeouts_fork": int(m.group(7)),
                           "ooms_fork": int(m.group(6))}
            continue
        m = STAT.search(line)
        if m:
            out.setdefault("stats", {})[m.group(1)] = int(m.group(2))
    return out


def source_coverage(args, inputs: list[Path]) -> dict:
    """Run every corpus input once through the coverage build; line / branch / function
    coverage per file under --source-dir (llvm-cov export -summary-only)."""
    prof = args.report.parent / (args.report.name + "-cov")
    shutil.rmtree(prof, ignore_errors=True)
    prof.mkdir(parents=True)
    env = dict(__import__("os").environ, LLVM_PROFILE_FILE=str(prof / "run-%p.profraw"))
    subprocess.run([str(args.coverage_bin), "-runs=0", f"-max_len={args.max_len}",
                    *map(str, inputs)], env=env, capture_output=True, timeout=1800)
    raws = sorted(map(str, prof.glob("*.profraw")))
    if not raws:
        return {"error": "no profile written"}
    merged = prof / "merged.profdata"
    subprocess.run([args.llvm_profdata, "merge", "-sparse", *raws, "-o", str(merged)],
                   check=True, capture_output=True)
    exp = subprocess.run([args.llvm_cov, "export", "-summary-only", f"-instr-profile={merged}",
                          str(args.coverage_bin)], check=True, capture_output=True, text=True)
    src = str(args.source_dir.resolve())
    files = {}
    for f in json.loads(exp.stdout)["data"][0]["files"]:
        name = str(Path(f["filename"]).resolve())
        if not name.startswith(src):
            continue
        s = f["summary"]
        files[Path(name).name] = {k: {"covered": s[k]["covered"], "count": s[k]["count"]}
                                  for k in ("lines", "branches", "functions")}
    total = {k: {"covered": sum(v[k]["covered"] for v in files.values()),
                 "count": sum(v[k]["count"] for v in files.values())}
             for k in ("lines", "branches", "functions")}
    return {"files": files, "total": total}


def pct(d) -> str:
    return f"{100.0 * d['covered'] / d['count']:.1f} % ({d['covered']}/{d['count']})" \
        if d["count"] else "-"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", required=True, type=Path)
    ap.add_argument("--seconds", type=int, default=600)
    ap.add_argument("--seeds", required=True, type=Path)
    ap.add_argument("--corpus", required=True, type=Path)
    ap.add_argument("--artifacts", required=True, type=Path)
    ap.add_argument("--report", required=True, type=Path, help="path without suffix")
    ap.add_argument("--jobs", type=int, default=1, help=">1: libFuzzer fork mode")
    ap.add_argument("--max-len", type=int, default=4096)
    ap.add_argument("--coverage-bin", type=Path, help="clang source-coverage build of the target")
    ap.add_argument("--llvm-profdata", default="llvm-profdata-14")
    ap.add_argument("--llvm-cov", default="llvm-cov-14")
    ap.add_argument("--source-dir", type=Path, default=Path("firmware/src/core"))
    args = ap.parse_args(argv)
    for d in (args.corpus, args.artifacts, args.report.parent):
        d.mkdir(parents=True, exist_ok=True)
    seeds = sorted(args.seeds.glob("*"))
    before = {p.name for p in args.artifacts.iterdir()}

    # coverage of the committed seeds alone (one pass, no mutation)
    seed_run = subprocess.run([str(args.bin), "-runs=0", f"-max_len={args.max_len}",
                               str(args.seeds)], capture_output=True, text=True, timeout=300)
    seed_cov = parse(seed_run.stderr).get("inited", {})

    cmd = [str(args.bin), str(args.corpus), str(args.seeds),
           f"-max_total_time={args.seconds}", "-print_final_stats=1",
           f"-artifact_prefix={args.artifacts}/", f"-max_len={args.max_len}", "-timeout=20",
           "-rss_limit_mb=2048", "-use_value_profile=1", "-reduce_inputs=1"]
    if args.jobs > 1:
        cmd += [f"-fork={args.jobs}", "-ignore_crashes=1", "-ignore_timeouts=1",
                "-ignore_ooms=1"]
    print("running:", " ".join(cmd), flush=True)
    t0 = time.monotonic()
    log = args.report.with_suffix(".log")
    with open(log, "w") as f:
        proc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, text=True,
                              timeout=args.seconds + 600)
    wall = time.monotonic() - t0
    res = parse(log.read_text(errors="replace"))
    new_art = sorted(p.name for p in args.artifacts.iterdir()
                     if p.name not in before and p.name.startswith(KINDS))
    last, stats = res.get("last", {}), res.get("stats", {})
    execs = stats.get("number_of_executed_units", last.get("execs", 0))
    fig = {
        "target": "firmware link parser + message handlers (firmware/src/core on the host HAL), "
                  "libFuzzer + ASan + UBSan",
        "seconds": args.seconds, "wall_seconds": round(wall, 1), "jobs": args.jobs,
        "executions": execs,
        "execs_per_second": stats.get("average_exec_per_sec", round(execs / max(wall, 1e-9))),
        "coverage_edges": last.get("cov"), "coverage_features": last.get("ft"),
        "seed_coverage_edges": seed_cov.get("cov"), "seed_coverage_features": seed_cov.get("ft"),
        "seeds": len(seeds), "corpus_units": last.get("corpus_units"),
        "new_units": stats.get("new_units_added"),
        "peak_rss_mb": stats.get("peak_rss_mb"),
        "crashes": len([a for a in new_art if a.startswith("crash-")]),
        "leaks": len([a for a in new_art if a.startswith("leak-")]),
        "timeouts": len([a for a in new_art if a.startswith("timeout-")]),
        "ooms": len([a for a in new_art if a.startswith("oom-")]),
        "artifacts": [str(args.artifacts / a) for a in new_art],
        "exit_code": proc.returncode,
        "command": " ".join(cmd), "log": str(log),
    }
    if args.coverage_bin:
        fig["source_coverage"] = source_coverage(args, [args.corpus, args.seeds])
    problems = fig["crashes"] + fig["leaks"] + fig["timeouts"] + fig["ooms"]
    if proc.returncode != 0 and problems == 0:
        fig["crashes"] = 1  # the fuzzer stopped on something it did not save: count it
        problems = 1
    args.report.with_suffix(".json").write_text(json.dumps(fig, indent=2) + "\n")
    md = [
        "# Link fuzzing (libFuzzer, ASan + UBSan)", "",
        "Target: the firmware's MAVLink parser and message handlers (firmware/src/core: link, "
        "sign, sha256, upload, params, app, control with the generated law) on the host HAL of "
        "tests/firmware, driven like src/main.c (firmware/fuzz/fuzz_link.c). Seeds: "
        f"{fig['seeds']} inputs of valid frames packed by pymavlink (firmware/fuzz/corpus).", "",
        "| time (s) | executions | exec/s | coverage edges (seeds alone) | features (seeds alone) "
        "| corpus | crashes | leaks | timeouts | OOMs |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {fig['seconds']} | {fig['executions']} | {fig['execs_per_second']} | "
        f"{fig['coverage_edges']} ({fig['seed_coverage_edges']}) | {fig['coverage_features']} "
        f"({fig['seed_coverage_features']}) | {fig['corpus_units']} | {fig['crashes']} | "
        f"{fig['leaks']} | {fig['timeouts']} | {fig['ooms']} |", "",
        f"Command: `{fig['command']}`", "",
    ]
    cov = fig.get("source_coverage", {})
    if cov.get("files"):
        md += [f"Source coverage of {args.source_dir} by the final corpus (clang coverage build, "
               "each input run once):", "",
               "| file | lines | branches | functions |", "|---|---|---|---|"]
        for name, v in sorted(cov["files"].items()):
            if not v["lines"]["count"]:
                continue
            md.append(f"| {name} | {pct(v['lines'])} | {pct(v['branches'])} | "
                      f"{pct(v['functions'])} |")
        t = cov["total"]
        md += [f"| **all** | {pct(t['lines'])} | {pct(t['branches'])} | {pct(t['functions'])} |",
               ""]
    if fig["artifacts"]:
        md += ["Inputs that failed:", ""] + [f"- `{a}`" for a in fig["artifacts"]] + [""]
    args.report.with_suffix(".md").write_text("\n".join(md))
    print("\n".join(md))
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The sweep runner: the Dask path gives what the process pool and the inline path give; the
CLI's list and its user errors."""
import json

import pytest

from scout_host.studies.dlcc import Search, run_searches
from scout_host.studies.report import CaseResult, Row
from scout_host.studies.runner import Runner
from scout_host.studies.tasks import RunSpec, evaluate

from .test_dlcc import hold_trajectory


def specs():
    base = RunSpec(robot="scout3", traj="line_traj", arms=(0, 1), mode="coop", law="psa1", duration=0.05)
    return [base.with_payload(p) for p in (0.0, 0.3, 0.6)] + [
        RunSpec(robot="scout3", traj="line_traj", arms=(0,), mode="alone", payload=0.2, law="psa1",
                duration=0.05)]


def test_dask_path_equals_the_pool_path(cluster, scout, tmp_path):
    items = specs()
    with Runner(workers=1) as r:
        inline = r.map(evaluate, items)
    with Runner(workers=2) as r:
        pool = r.map(evaluate, items)
    with Runner(scheduler=cluster.scheduler_address) as r:
        dask = r.map(evaluate, items)
        assert r.kind.startswith("dask")
    for res in (inline, pool, dask):                   # wall-clock timings differ, nothing else
        for d in res:
            d.pop("gain_ms_per_step")
    assert inline == pool == dask
    assert inline[2]["peak_squeeze_N"] > 0 and inline[0]["peak_squeeze_N"] is None   # no object
    # a DLCC search through either runner lands on the same bracket
    spec = RunSpec(robot="scout3", traj=hold_trajectory(tmp_path), arms=(0,), mode="alone", law="exact")
    out = []
    for kw in ({"workers": 2}, {"scheduler": cluster.scheduler_address}):
        with Runner(**kw) as r:
            out.append(run_searches([Search("hold", task=spec.with_payload, tol=2e-3)], evaluate, r.map, k=2)[0])
    assert out[0]["bracket_kg"] == out[1]["bracket_kg"] and out[0]["runs"] == out[1]["runs"]


def test_cli_list_and_unknown_study(capsys):
    from scout_host.studies.cli import main
    assert main(["list"]) == 0
    names = capsys.readouterr().out
    for n in ("scout-alone", "scout-coop", "scout-coop-dlcc", "scout-flex", "planar-circle", "planar-line",
              "arm7-helix", "optimal-sdc", "thesis-tendon", "thesis-flexjoint", "thesis-backstepping",
              "scout-montecarlo", "planar-circle-alone"):
        assert n in names
    assert main(["no-such-case"]) == 2
    assert "unknown study" in capsys.readouterr().err
    assert main(["scout-coop", "--workers", "0"]) == 2


def test_report_writes_table_and_json_keyed_by_row(tmp_path):
    res = CaseResult("x", "A case", [Row("dlcc", "DLCC", 0.2808, "kg", 0.279, digits=4),
                                     Row("err", "peak error", 0.03, "mm", 2.0, "< 2"),
                                     Row("bind", "binds", "joint 3 at t = 1.4 s", "", None, "joint 3")])
    res.write(tmp_path)
    md = (tmp_path / "table.md").read_text()
    assert "| DLCC | 0.279 kg | 0.2808 kg | +0.0018 (+0.6 %) |" in md and "within" in md and "same" in md
    js = json.loads((tmp_path / "results.json").read_text())
    assert js["rows"]["dlcc"]["study"] == 0.279 and js["rows"]["dlcc"]["ours"] == 0.2808
    assert js["rows"]["dlcc"]["difference"] == pytest.approx(0.0018)

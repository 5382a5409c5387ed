"""Loader validation: every defect of a description is a RobotDescriptionError naming the
file and the field, and the CLI turns it into a non-zero exit with the message on stderr,
writing nothing."""
import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from scout_model.robot import RobotDescriptionError, load_spec

ROOT = Path(__file__).resolve().parents[2]

# A minimal valid two-joint description, as data; `to_toml` writes it.
GOOD = {
    "name": "twolink",
    "description": "test arm",
    "gravity": [0.0, 0.0, -9.81],
    "dh": [{"d": 0.1, "a": 0.0, "alpha_deg": -90.0},
           {"d": 0.0, "a": 0.3, "alpha_deg": 0.0}],
    "links": [{"mass": 0.5, "com": [0.0, 0.0, 0.0], "inertia": [0.001, 0.001, 0.001]},
              {"mass": 0.4, "com": [-0.15, 0.0, 0.0], "inertia": [0.0001, 0.003, 0.003]}],
    "joints": [{"name": f"j{i}", "type": "revolute", "limits": [-3.0, 3.0],
                "friction": {"viscous": 0.02, "coulomb": 0.01, "static": 0.005,
                             "stribeck_velocity": 0.02},
                "actuator": {"stall_torque": 1.0, "no_load_speed": 3.0}} for i in (1, 2)],
}


def _val(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_val(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def to_toml(d: dict) -> str:
    lines = [f"{k} = {_val(v)}" for k, v in d.items()
             if not (isinstance(v, list) and v and isinstance(v[0], dict)) and not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_val(x)}" for kk, x in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for row in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {_val(x)}" for kk, x in row.items()]
    return "\n".join(lines) + "\n"


def mutate(fn):
    d = copy.deepcopy(GOOD)
    fn(d)
    return d


def _set(path, value):
    def f(d):
        *head, last = path
        for p in head:
            d = d[p]
        d[last] = value
    return f


def _del(path):
    def f(d):
        *head, last = path
        for p in head:
            d = d[p]
        del d[last]
    return f


SERVO = {"model": "HS-322HD", "pulse_min_us": 570, "pulse_max_us": 2430, "angle_at_min": 0.0,
         "angle_at_max": 3.14, "deadband_us": 5.0, "datasheet_stall_torque": 0.294,
         "datasheet_no_load_speed": 5.511, "stall_error_us": 40.0}

# (id, mutation, words the message must contain besides the path)
DEFECTS = [
    # a servo's damping is its motor's back-EMF, and the gear's viscous friction is the joint's
    ("servo-damping-field", _set(["joints", 0, "servo"], dict(SERVO, damping=0.02)),
     ["servo.damping", "back-EMF", "friction.viscous"]),
    ("servo-drive-unknown", _set(["joints", 0, "servo"], dict(SERVO, drive="antiphase")),
     ["servo.drive", "coast", "brake"]),
    ("unknown-top-field", _set(["colour"], "red"), ["colour", "unknown"]),
    ("unknown-link-field", _set(["links", 1, "colour"], "red"), ["links", "colour"]),
    ("unknown-friction-field", _set(["joints", 0, "friction", "visc"], 0.1), ["friction", "visc"]),
    ("missing-link-mass", _del(["links", 1, "mass"]), ["links", "mass"]),
    ("missing-gravity", _del(["gravity"]), ["gravity"]),
    ("missing-actuator-field", _del(["joints", 1, "actuator", "stall_torque"]), ["stall_torque"]),
    ("wrong-type-mass", _set(["links", 1, "mass"], "heavy"), ["links", "mass"]),
    ("wrong-type-com", _set(["links", 0, "com"], "origin"), ["links", "com"]),
    ("wrong-type-dh", _set(["dh", 0, "d"], [0.1]), ["dh", "d"]),
    ("wrong-joint-type", _set(["joints", 0, "type"], "rotary"), ["joints", "type"]),
    ("negative-mass", _set(["links", 0, "mass"], -0.1), ["links", "mass"]),
    ("inertia-negative", _set(["links", 1, "inertia"], [0.001, -0.002, 0.001]), ["links", "inertia"]),
    ("inertia-zero", _set(["links", 0, "inertia"], [0.0, 0.0, 0.0]), ["links", "inertia"]),
    ("inertia-products-indefinite", _set(["links", 1, "inertia_products"], [0.005, 0.0, 0.0]),
     ["links", "inertia"]),
    ("dh-shorter-than-joints", lambda d: d["dh"].pop(), ["dh"]),
    ("dh-longer-than-joints", lambda d: d["dh"].append({"d": 0.0, "a": 0.1, "alpha_deg": 0.0}),
     ["dh"]),
]


@pytest.fixture
def good_file(tmp_path):
    p = tmp_path / "good.toml"
    p.write_text(to_toml(GOOD))
    return p


def test_good_description_loads(good_file):
    """Control: the unmutated description is valid, so each failure below is the defect's."""
    spec = load_spec(good_file)
    assert spec.n == 2 and spec.links[1].mass == 0.4 and spec.dh[0].alpha_deg == -90.0


def _write_bad(tmp_path, mutation):
    p = tmp_path / "bad_robot.toml"
    p.write_text(to_toml(mutate(mutation)))
    return p


@pytest.mark.parametrize("case,mutation,words", DEFECTS, ids=[d[0] for d in DEFECTS])
def test_defect_raises_naming_file_and_field(tmp_path, case, mutation, words):
    p = _write_bad(tmp_path, mutation)
    with pytest.raises(RobotDescriptionError) as ei:
        load_spec(p)
    msg = str(ei.value)
    assert str(p) in msg, msg
    for w in words:
        assert w in msg, f"{case}: {w!r} not in {msg!r}"


@pytest.mark.parametrize("case,mutation,words", DEFECTS, ids=[d[0] for d in DEFECTS])
def test_cli_main_rejects_defect(tmp_path, capsys, monkeypatch, case, mutation, words):
    """scout-codegen emit-c --robot BAD.toml --out DIR (in-process): non-zero return, the
    loader's message on stderr, nothing written."""
    from scout_codegen.cli import main
    monkeypatch.setenv("SCOUT_CACHE_DIR", str(tmp_path / "cache"))
    p = _write_bad(tmp_path, mutation)
    out = tmp_path / "out"
    rc = main(["emit-c", "--robot", str(p), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc != 0
    assert str(p) in err, err
    for w in words:
        assert w in err, f"{case}: {w!r} not in {err!r}"
    assert not out.exists() or not any(out.iterdir())
    assert not (tmp_path / "cache").exists()


# the real command line for one defect of each class (each run costs an interpreter start)
CLI_CASES = ["unknown-link-field", "missing-link-mass", "wrong-type-mass", "negative-mass",
             "inertia-negative", "dh-shorter-than-joints"]


def test_cli_process_rejects_each_defect_class(tmp_path):
    """`python -m scout_codegen.cli emit-c --robot BAD.toml --out DIR`: non-zero exit status,
    the loader's message (file and field) on stderr, no traceback, nothing written."""
    env = dict(os.environ, SCOUT_CACHE_DIR=str(tmp_path / "cache"))
    procs = []
    for case, mutation, words in [d for d in DEFECTS if d[0] in CLI_CASES]:
        d = tmp_path / case
        d.mkdir()
        p = _write_bad(d, mutation)
        out = d / "out"
        procs.append((case, p, out, words, subprocess.Popen(
            [sys.executable, "-m", "scout_codegen.cli", "emit-c", "--robot", str(p), "--out", str(out)],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    assert len(procs) == len(CLI_CASES)
    for case, p, out, words, proc in procs:
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode != 0, f"{case}: exit 0, stdout {stdout!r}"
        assert str(p) in stderr, f"{case}: {stderr!r}"
        for w in words:
            assert w in stderr, f"{case}: {w!r} not in {stderr!r}"
        assert "Traceback" not in stderr, f"{case}: {stderr}"
        assert not out.exists() or not any(out.iterdir()), f"{case}: wrote {list(out.iterdir())}"
    assert not (tmp_path / "cache").exists()

"""scout-host signing against the simulated firmware (its own SHA-256 and timestamp checks): a
key provisioned from the CLI, then parameter changes and a whole run taken only when signed with
it, refused (and explained) unsigned or with another key; reads stay open; signing off again.
And the key file's own errors."""
import json
import os
import subprocess
import sys

import pytest

from scout_host.link.signing import KeyFileError, load_key, timestamp_now, write_new_key


def cli(port, *args, timeout=240):
    return subprocess.run([sys.executable, "-m", "scout_host", *map(str, args), "--port", port],
                          capture_output=True, text=True, timeout=timeout)


def test_a_signed_robot_from_the_command_line(sim_pty, tmp_path):
    key, other = tmp_path / "robot.key", tmp_path / "other.key"
    write_new_key(key)
    write_new_key(other)
    assert oct(key.stat().st_mode & 0o777) == "0o600"
    P = sim_pty.port
    r = cli(P, "signing", "setup", key)
    assert r.returncode == 0 and "signing key provisioned" in r.stdout, r.stderr
    r = cli(P, "params", "set", "TELEM_RATE_HZ", "10")
    assert r.returncode == 2 and r.stderr.strip().endswith(
        "(the firmware has a signing key and takes commands only signed with it: pass "
        "--sign-key FILE)")
    r = cli(P, "params", "set", "TELEM_RATE_HZ", "10", "--sign-key", other)
    assert r.returncode == 2 and "is --sign-key the key it holds?" in r.stderr
    r = cli(P, "params", "get", "TELEM_RATE_HZ")                 # reads need no key
    assert r.returncode == 0 and r.stdout.split() == ["TELEM_RATE_HZ", "20"]
    r = cli(P, "signing", "setup", other)                        # a new key needs the old one
    assert r.returncode == 2 and "already has a signing key" in r.stderr
    r = cli(P, "run", "line_traj", "--out", tmp_path / "unsigned", "--no-plots")
    assert r.returncode != 0
    s = json.loads((tmp_path / "unsigned" / "summary.json").read_text())
    assert s["outcome"] in ("rejected", "start_refused") and "--sign-key" in s["message"]
    r = cli(P, "run", "line_traj", "--out", tmp_path / "signed", "--no-plots", "--tolerance-mm",
            "60", "--sign-key", key)
    s = json.loads((tmp_path / "signed" / "summary.json").read_text())
    assert r.returncode == 0 and s["outcome"] == "success", s["message"]
    r = cli(P, "signing", "off", "--sign-key", key)
    assert r.returncode == 0 and "signing off" in r.stdout
    r = cli(P, "params", "set", "TELEM_RATE_HZ", "20")
    assert r.returncode == 0, r.stderr


def test_key_files(tmp_path):
    k = tmp_path / "k"
    key = write_new_key(k)
    assert load_key(k) == key and len(key) == 32
    with pytest.raises(KeyFileError, match="exists: not overwritten"):
        write_new_key(k)
    (tmp_path / "zero").write_text("00" * 32 + "\n")
    with pytest.raises(KeyFileError, match="all-zero key means 'signing off'"):
        load_key(tmp_path / "zero")
    (tmp_path / "short").write_text("abcd\n")
    with pytest.raises(KeyFileError, match="expected 64 hexadecimal digits .* found 4 characters"):
        load_key(tmp_path / "short")


def test_timestamps_follow_the_signing_epoch():
    # 10 us units since 2015-01-01: 2026 is about 11.9 years on
    years = timestamp_now() / 1e5 / 86400 / 365.25
    assert 11 < years < 40


def test_signing_help_has_examples(capsys):
    from scout_host.cli import main
    for cmd in (["signing"], ["signing", "setup"]):
        with pytest.raises(SystemExit) as e:
            main([*cmd, "--help"])
        assert e.value.code == 0
        out = capsys.readouterr().out
        assert "examples:" in out and "scout-host signing setup" in out and "--sign-key" in out

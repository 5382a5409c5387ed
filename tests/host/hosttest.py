"""The host tests' CLI runners (a uniquely named module: every test folder has a conftest)."""
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def cli(*args, cwd=None, timeout=180, **kw) -> subprocess.CompletedProcess:
    """`scout-host ARGS` in a fresh interpreter; returns the completed process (text output)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "scout_host", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, env=env, **kw)


def main(*args, capsys=None):
    """`scout-host ARGS` in this process: (exit code, stdout, stderr)."""
    from scout_host.cli import main as scout_main
    try:
        code = scout_main([str(a) for a in args])
    except SystemExit as e:            # argparse: --help, usage errors
        code = e.code
    out = capsys.readouterr() if capsys is not None else None
    return code, (out.out if out else ""), (out.err if out else "")


def spawn(*args, cwd=None) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "scout_host", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)

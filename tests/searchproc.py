"""Test helper: a `python -m reproduce search ...` subprocess killed with SIGKILL, as a
power cut or `kill -9` would stop it, once its wolves.csv holds a given number of rows."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def kill_after_rows(args: list[str], out: Path, rows: int, timeout: float = 180) -> tuple[int, str]:
    """Run `python -m reproduce` with `args` (its --out is `out`), SIGKILL it as soon as
    out/wolves.csv has `rows` rows (or at `timeout` seconds); return (the rows it had then,
    the process's stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", "reproduce", *args], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    done = 0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "wolves.csv").exists():
                done = len((out / "wolves.csv").read_text().splitlines()) - 1
                if done >= rows:
                    break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        _, err = proc.communicate(timeout=60)
    return done, err

"""Test-wide settings: headless pygame, quiet TensorFlow, the repo root importable."""

import fcntl
import os
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import agents  # noqa: F401,E402  (TensorFlow environment defaults before TF loads)


@pytest.fixture
def ray_exclusive():
    """Tests that start Ray hold this lock for their whole run, whichever xdist worker they
    are on: `ray stop` (the cluster test's clean-up) stops every Ray on the machine, so no
    other Ray test may be running then."""
    path = Path(tempfile.gettempdir()) / "ddpg-gwo-tests-ray.lock"
    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)

"""Test helper: where the repository and the tests' stored data are, wherever a test file sits."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"

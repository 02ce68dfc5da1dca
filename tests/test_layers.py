"""The import-linter contracts in pyproject.toml hold the layers: the tree as it is keeps
them, and an import up a layer, planted in a copy, breaks them."""

import os
import shutil
import subprocess
import sys

import pytest
from testroot import ROOT

LINT = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; "
        "sys.exit(lint_imports_command())", "--no-cache"]


def _copy(tmp_path):
    for name in ("envs", "agents", "optimizer", "reproduce"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def _lint(root):
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(LINT, cwd=root, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("module, planted, contract", [
    ("reproduce/run/rundir.py", "from reproduce.pipeline import STAGES", "inside reproduce"),
    ("reproduce/search/wolf.py", "from reproduce.search.driver import WORKER_MAX_TASKS", "inside search"),
    ("reproduce/studies/robotarm/seeds.py", "from reproduce.studies.tuners.plan import FULL",
     "each study stands alone"),
    ("optimizer/gwo.py", "from reproduce.config import ConfigError", "optimizer imports nothing"),
])
def test_an_import_up_a_layer_breaks_a_contract(tmp_path, module, planted, contract):
    root = _copy(tmp_path)
    kept = _lint(root)
    assert kept.returncode == 0 and "0 broken" in kept.stdout, kept.stdout[-2000:]
    path = root / module
    path.write_text(path.read_text() + f"\n{planted}  # noqa\n")
    broken = _lint(root)
    assert broken.returncode != 0 and "0 broken" not in broken.stdout, broken.stdout[-2000:]
    assert contract in " ".join(broken.stdout.split()).split("Broken contracts")[1]  # named there

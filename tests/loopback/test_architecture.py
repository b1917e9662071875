"""The package layers of docs/interfaces.md §2 hold: `lint-imports` (the venv's import-linter, contracts in
pyproject.toml) keeps every contract; and the contracts are not vacuous: a tree with a forbidden import fails them."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.processes import REPO_ROOT

PACKAGES = ("avvms", "sitl", "autopilot", "mav_bridge", "tests")  # the root packages of the contracts


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """`lint-imports` over the packages under `root` (its pyproject.toml), without a cache directory."""
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.fail(f"{exe} not found: install the test extra (import-linter)")
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run([str(exe), "--no-cache"], cwd=root, env=env, capture_output=True, text=True, timeout=300)


def test_every_import_contract_is_kept():
    proc = lint_imports(REPO_ROOT)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout
    assert verdict(proc.stdout, "Layers: avvms") == "KEPT"


@pytest.mark.parametrize(("module", "line", "contract"), [
    ("autopilot/commander.py", "import sitl.world", "The autopilot never imports sitl"),
    ("sitl/world.py", "import autopilot.control.base", "sitl takes of the autopilot only autopilot.vehicle"),
    ("autopilot/vehicle/geometry.py", "import autopilot.modes.navigation", "autopilot.vehicle imports no other"),
    ("mav_bridge/links.py", "import autopilot.vehicle", "mav_bridge imports none of our packages"),
    ("avvms/bench/gcs.py", "import tests.support.processes", "The product never imports the tests"),
])
def test_a_forbidden_import_breaks_its_contract(tmp_path, module, line, contract):
    for name in PACKAGES:
        shutil.copytree(REPO_ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO_ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with open(tmp_path / module, "a") as f:
        f.write(f"\n{line}  # noqa: E402\n")
    proc = lint_imports(tmp_path)
    assert proc.returncode != 0, proc.stdout[-3000:]
    assert verdict(proc.stdout, contract) == "BROKEN", proc.stdout[-3000:]


def verdict(report: str, contract: str) -> str:
    """KEPT or BROKEN: the verdict printed after the contract whose name starts with `contract`."""
    words = " ".join(report.split())  # the report wraps long names over lines
    after = words[words.index(contract):]
    return min(("KEPT", "BROKEN"), key=lambda v: after.find(v) if v in after else len(after))

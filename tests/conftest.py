"""Test kinds by folder: the first folder under tests/ is the kind and its marker.

- `unit`: in-process, fast, no sockets and no child processes (the guard of `tests.support.socket_guard`).
- `simulation`: in-process physics and closed-loop runs over many seconds of vehicle time; same guard.
- `loopback`: real processes or sockets on 127.0.0.1, no real ground-station client.
- `e2e`: real clients (MAVSDK, MAVProxy, a pymavlink ground station) against the real sitl + autopilot.

A test file outside these folders fails collection.

A `slow` test (any kind) is a long run with two budgets: the default run (CI) gives it the short one, `pytest -m slow
--full-budget` the full one; it reads which from the `budget` fixture.
"""

from __future__ import annotations

import compileall
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.support import socket_guard

pytest_plugins = ["pytester"]  # tests/unit/test_socket_guard.py runs a guarded test in a sandbox

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent
KINDS = ("unit", "simulation", "loopback", "e2e")
PACKAGES = ("autopilot", "sitl", "mav_bridge", "avvms", "tests")  # the code of this checkout the tests import
SOCKET_FREE_KINDS = ("unit", "simulation")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--full-budget", action="store_true",
                     help="run the `slow` tests on their full budget (more seeds, longer runs), not the short one")


def _compile_bytecode() -> None:
    """Byte-compile this checkout and the generated MAVLink dialect once (`__pycache__`, where the numba kernels
    are cached too). Under PYTHONDONTWRITEBYTECODE (set in this machine's sessions) no process writes its .pyc, so
    without this each of the few hundred processes the tests start compiles every module it imports from source:
    a stack start (sim + sitl + autopilot + bridge) took 4.9 CPU s instead of 2.8 on a fresh clone."""
    from mav_bridge import dialect

    for package in PACKAGES:
        if not compileall.compile_dir(REPO_ROOT / package, quiet=1):
            raise pytest.UsageError(f"cannot byte-compile {REPO_ROOT / package}")
    compileall.compile_file(dialect.load().__file__, quiet=1)


def pytest_configure(config: pytest.Config) -> None:
    """Every process a test starts runs this checkout's code (PYTHONPATH, inherited by the xdist workers); its
    modules are byte-compiled once (`_compile_bytecode`) and its numba kernels compiled or loaded once by
    `avvms kernels` before the workers start, so that parallel workers and the plants and autopilots they start do
    not each compile them (kernels on a cold cache: ~30 s of CPU each)."""
    path = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = str(REPO_ROOT) + (os.pathsep + path if path else "")
    # pytest's assertion rewriting caches the rewritten test modules in __pycache__ unless bytecode writing is off;
    # off, every xdist worker rewrote all of them at its collection (8-10 s of CPU instead of 4)
    sys.dont_write_bytecode = False
    if hasattr(config, "workerinput"):  # an xdist worker: the controller has done the rest
        return
    # `--dist loadfile` hands the modules out in collection order (LONGEST_FIRST) only without pytest-xdist's
    # default re-sort of them by their number of tests (3.x `--loadscope-reorder`), which put the long modules last
    config.option.loadscopereorder = False
    _compile_bytecode()
    done = subprocess.run([sys.executable, "-m", "avvms", "kernels"], cwd=REPO_ROOT, capture_output=True, text=True,
                          timeout=600)
    if done.returncode != 0:
        raise pytest.UsageError(f"avvms kernels failed:\n{done.stdout}{done.stderr}")


@dataclass(frozen=True)
class Budget:
    """Which budget a `slow` test runs on: `pick(short, full)` returns the value of that budget."""

    full: bool

    def pick(self, short, full):
        return full if self.full else short


@pytest.fixture(scope="session")
def budget(request: pytest.FixtureRequest) -> Budget:
    return Budget(bool(request.config.getoption("--full-budget")))


def kind_of(path: Path) -> str | None:
    """The kind of the test file at `path`: its first folder under tests/ if that is a kind, else None."""
    try:
        parts = path.resolve().relative_to(TESTS_DIR).parts
    except ValueError:
        return None
    return parts[0] if len(parts) > 1 and parts[0] in KINDS else None


FIRST = "loopback/avvms/campaign/test_campaign.py"
"""The longest module (its flights free-run on both CPUs): it starts first, with the in-process kinds
(`BESIDE_FIRST`) beside it and then the rest, longest first (`LONGEST_FIRST`)."""
BESIDE_FIRST = ("unit", "simulation")
"""Kinds whose tests wait on nothing but their own computation: beside the campaign a slower CPU only makes them
take longer, where the process tests' wall-clock waits (a stop after SIGTERM, a UDP burst drained) failed on a
saturated machine (the campaign, the paper and the mission scenario at once, load 7)."""
LONGEST_FIRST = (  # the process modules of longest wall time, longest first: per-module wall time with `-n 2 --dist
    # loadfile` on the loaded 2-core machine (2026-12-20 06:45, s): paper 113 (two free-running flights: it follows the
    # campaign instead of running beside it), mission scenario 55, faults 48 (72 before its stacks were
    # function-scoped), load 45, pymavlink 44, launcher 43, offboard 43, stack 35, MAVSDK mission 32, signing 31, crash
    # safety 29, MAVSDK action 27, inair restart 26, MAVSDK 26
    "loopback/avvms/scenarios/test_paper.py",
    "e2e/test_mission_scenario.py",
    "e2e/test_faults_e2e.py",
    "loopback/avvms/test_load.py",
    "e2e/test_pymavlink_e2e.py",
    "loopback/avvms/test_launcher.py",
    "e2e/test_offboard_attitude_e2e.py",
    "loopback/avvms/test_stack.py",
    "e2e/test_mavsdk_mission_e2e.py",
    "e2e/test_signing_e2e.py",
    "loopback/avvms/test_crash_safety.py",
    "e2e/test_mavsdk_action_e2e.py",
    "e2e/test_inair_restart_e2e.py",
    "loopback/autopilot/gcs/test_mavsdk.py",
    "e2e/test_mavproxy_e2e.py",
    "loopback/autopilot/gcs/test_mavproxy.py",
    "loopback/sitl/test_hil_domains.py",
    "loopback/avvms/test_fleet.py",
)
RUN_LAST = (  # after every other module, in the run's tail where fewer processes compete: the fuzz's hang criterion,
    # the autopilot's CPU s per vehicle s, grows when other processes slow its free-running vehicle (its ground-station
    # work is per wall second); mid-run on a saturated machine (load 7) it failed at 3.2x and 4.3x its bound of 3
    "loopback/test_fuzz_ports.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test with its folder's kind (a test outside the kind folders is an error), and order the modules:
    `FIRST`, the `BESIDE_FIRST` kinds, `LONGEST_FIRST`, the others, `RUN_LAST`. With pytest-xdist's `--dist loadfile`
    each module goes whole to the next free worker in this order, so the long ones start early and the short ones
    fill in around them (longest-processing-time-first scheduling)."""
    others = 2 + len(LONGEST_FIRST)  # every module not named: after LONGEST_FIRST (rank 1: the BESIDE_FIRST kinds)
    rank = {FIRST: 0} | {name: 2 + i for i, name in enumerate(LONGEST_FIRST)} | dict.fromkeys(RUN_LAST, others + 1)

    def order(item: pytest.Item) -> int:
        path = Path(str(item.path))
        try:
            name = path.resolve().relative_to(TESTS_DIR).as_posix()
        except ValueError:
            return others
        return rank.get(name, 1 if kind_of(path) in BESIDE_FIRST else others)

    items.sort(key=order)  # stable: the collection order within and outside the list is kept
    stray = []
    for item in items:
        kind = kind_of(Path(str(item.path)))
        if kind is None:
            stray.append(item.nodeid)
        else:
            item.add_marker(getattr(pytest.mark, kind))
    if stray:
        raise pytest.UsageError(f"tests outside tests/{{{','.join(KINDS)}}}/ (move them to their kind): {stray}")


@pytest.fixture(autouse=True)
def _socket_free_guard(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """Unit and simulation tests: opening a socket or starting a process fails the test."""
    if any(request.node.get_closest_marker(kind) for kind in SOCKET_FREE_KINDS):
        socket_guard.install(monkeypatch, request.node.nodeid)

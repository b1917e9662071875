"""`avvms sim` killed with SIGKILL (no chance to stop its children): the children die with it (PR_SET_PDEATHSIG),
no process of the run is left behind."""

from __future__ import annotations

import os
import signal

from tests.loopback.avvms.conftest import SimProcess, wait_until


def test_sigkill_of_the_sim_takes_its_children_along(tmp_path):
    sim = SimProcess(tmp_path)
    try:
        sim.wait_running()
        children = sim.children()
        assert sorted(argv[3] for argv in children.values()) == ["autopilot", "bridge", "sitl"], children
        for pid in children:  # children of the sim itself, not re-parented yet
            ppid = int(open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[1])
            assert ppid == sim.proc.pid
        os.kill(sim.proc.pid, signal.SIGKILL)
        assert sim.proc.wait(10) == -signal.SIGKILL
        assert wait_until(lambda: not sim.processes(), 20.0), sim.processes()
    finally:
        if sim.proc.poll() is None:
            sim.stop()
        for pid in sim.processes():  # never leave a process behind, even when the check failed
            os.kill(pid, signal.SIGKILL)

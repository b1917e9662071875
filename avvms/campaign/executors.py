"""Where a campaign's runs execute; each executor yields the runs' results as they finish (docs/campaign.md §3).

`LocalPool`: up to `workers` worker processes on this machine at a time, one run each (`avvms campaign run-one`,
which calls `avvms.campaign.worker.execute`). With no more workers than CPUs, worker i runs on a CPU of its own
(its affinity set to it before it starts; the run's plant and autopilot inherit it, so parallel runs do not
share one lockstep CPU, `avvms.launcher.place_vehicle`); with more workers than CPUs the scheduler places every
process. Each run's plant listens on a free loopback port (`avvms.launcher.start_vehicle` picks one and retries
a lost race) and the autopilot's MAVLink outputs are send-only UDP, so runs in parallel do not collide. A worker
that outlives its run's timeout by `STARTUP_MARGIN_WALL_S` is killed and its run recorded as failed.

`RayExecutor`: each run a Ray task reserving one CPU (`num_cpus=1`), results taken with `ray.wait` as they
finish; the task records the Ray task, node and worker process that ran it.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from avvms.campaign.tasks import RunTask
from avvms.campaign.worker import failed_result, write_json_atomic
from avvms.launcher import Child, ProcessGroup

STARTUP_MARGIN_WALL_S = 180.0  # beyond a run's flight timeout: start-up (60 s per child at most) and scoring
POLL_WALL_S = 0.2
WORKER_LOG = "worker.out"


def available_cpus() -> list[int]:
    """The CPUs this process may run on."""
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count() or 1))


@dataclass
class _Job:
    task: RunTask
    group: ProcessGroup
    child: Child
    result_path: Path
    slot: int


class LocalPool:
    """Runs on this machine, `workers` at a time (see the module docstring)."""

    name = "local"

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError("--workers must be >= 1")
        self.workers = workers
        cpus = available_cpus()
        self.slot_cpus: list[frozenset[int] | None] = (
            [frozenset({cpus[i]}) for i in range(workers)] if workers <= len(cpus) else [None] * workers)

    def describe(self) -> dict:
        return {"workers": self.workers, "worker_cpus": [sorted(c) if c else None for c in self.slot_cpus]}

    def run(self, tasks: list[RunTask]) -> Iterator[dict]:
        """Yield each task's result as its run ends (in the order they end)."""
        pending, jobs = list(tasks), []
        try:
            while pending or jobs:
                free = sorted(set(range(self.workers)) - {j.slot for j in jobs})
                while pending and free:
                    jobs.append(self._start(pending.pop(0), free.pop(0)))
                for job in list(jobs):
                    result = self._finished(job)
                    if result is not None:
                        jobs.remove(job)
                        yield result
                time.sleep(POLL_WALL_S)
        finally:
            for job in jobs:
                job.group.stop()

    def _start(self, task: RunTask, slot: int) -> _Job:
        cpus = self.slot_cpus[slot]
        task = dataclasses.replace(task, pin_cpu=task.pin_cpu and cpus is not None)
        run_dir = Path(task.run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        task_path, result_path = run_dir / "task.json", run_dir / "result.json"
        result_path.unlink(missing_ok=True)
        write_json_atomic(task_path, dataclasses.asdict(task))
        group = ProcessGroup(run_dir)
        child = group.start("worker", ["campaign", "run-one", str(task_path), str(result_path)], cpus=cpus)
        return _Job(task, group, child, result_path, slot)

    def _finished(self, job: _Job) -> dict | None:
        """The job's result once its worker has exited (or been killed at its timeout); None while it runs."""
        code = job.child.process.poll()
        elapsed = time.monotonic() - job.child.started_s
        where = {"worker_pid": job.child.process.pid}
        if code is None:
            if elapsed <= job.task.timeout_wall_s + STARTUP_MARGIN_WALL_S:
                return None
            job.group.stop()
            return failed_result(job.task, f"timeout: worker killed after {elapsed:.0f} s wall:\n"
                                 f"{job.group.tail('worker')}", elapsed, **where)
        job.group.stop()
        if code == 0 and job.result_path.exists():
            return json.loads(job.result_path.read_text())
        return failed_result(job.task, f"worker exited with code {code} without a result:\n"
                             f"{job.group.tail('worker')}", elapsed, **where)


def _ray_run(task_fields: dict) -> dict:
    """A Ray task: one run in the Ray worker process (its plant and autopilot are children of that process); the
result names the task, the node and the worker's parent (the node's raylet)."""
    import ray

    from avvms.campaign.worker import execute

    result = execute(RunTask(**task_fields))
    context = ray.get_runtime_context()
    return result | {"ray": {"task_id": context.get_task_id(), "node_id": context.get_node_id(),
                             "node_ip": ray.util.get_node_ip_address(), "worker_parent_pid": os.getppid()}}


class RayExecutor:
    """Runs as Ray tasks on the cluster at `address` ("auto": the one this machine is part of; HOST:PORT: its
    head node's GCS address), one CPU reserved each (see the module docstring)."""

    name = "ray"

    def __init__(self, address: str) -> None:
        if importlib.util.find_spec("ray") is None:
            raise ValueError("--ray needs Ray: pip install '.[ray]'")
        self.address = address

    def describe(self) -> dict:
        return {"ray_address": self.address}

    def run(self, tasks: list[RunTask]) -> Iterator[dict]:
        """Submit every task, then yield each result as its task finishes (`ray.wait`). The plant and the autopilot
        of a Ray run are not pinned to a CPU: Ray reserves a CPU's worth of capacity, not a CPU."""
        import ray

        ray.init(address=self.address, log_to_driver=False)
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(_ray_run)
            refs = {remote.remote(dataclasses.asdict(dataclasses.replace(t, pin_cpu=False))): t for t in tasks}
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1)
                for ref in done:
                    task = refs.pop(ref)
                    try:
                        yield ray.get(ref)
                    except Exception as exc:  # noqa: BLE001 - a lost worker or node is a failed run
                        yield failed_result(task, f"ray task failed: {type(exc).__name__}: {exc}", host=None,
                                            worker_pid=None)
        finally:
            ray.shutdown()

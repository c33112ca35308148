"""Where the collaboration benchmark's shifts run: local processes, or tasks on a Ray cluster.

A shift (one section's settings and one seed: every planner and reference on it, ``work``:
:func:`~forehand.hrc.bench.collab.run_seed`) is the unit of work. An executor runs a list of them
and hands each result to ``on_result`` as it finishes, in whatever order they finish (the
caller keeps its file in order), so a results file grows while the run goes on.

A worker that dies (killed, out of memory, a lost node) loses only the shifts it was running:
the executor goes on with the others and returns the lost ones, and the caller says so; a
rerun with ``--resume`` does them. A shift that raises is a bug, not a loss: its error goes up.

- :class:`LocalExecutor`: ``workers`` spawned processes (at most ``workers`` shifts in flight,
  so a dead process takes no queued shift with it), or the calling process for one worker;
- :class:`RayExecutor`: one Ray task per shift (``max_retries=0``: a dead worker's shift is
  reported lost rather than silently run twice), on a local Ray started for the run or on an
  existing cluster (``address``), which is probed first so that an address where nothing
  answers fails in seconds. Ray is an optional extra (``pip install 'forehand[ray]'``).

Both run a shift the same way (:func:`run_task`: one thread for numpy's and torch's pools), so
their rows are the same, byte for byte, but for the wall-clock seconds.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

RAY_INSTALL = "pip install 'forehand[ray]' (ray==2.60.0)"
# A row's fields that measure the machine, not the shift: the rest is the same on any executor
WALL_CLOCK = ("wall_seconds", "median_replan_ms")
PROBE_SECONDS = 5.0  # how long a Ray address may take to accept a connection


@dataclass(frozen=True)
class Task:
    """One shift: ``section`` (a results file's section), its settings and the seed."""

    section: str
    settings: Any  # forehand.hrc.bench.collab.BenchSettings
    seed: int


OnResult = Callable[[Task, Any], None]


Work = Callable[[Any, int], Any]  # (settings, seed) -> result: a module-level function


def run_task(work: Work, settings, seed: int):
    """``work(settings, seed)`` with single-threaded math libraries (what a worker process of
    either executor does)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return work(settings, seed)


def _run_task_job(job):
    return run_task(*job)


class LocalExecutor:
    """``workers`` spawned processes (the calling process for ``workers <= 1``)."""

    name = "local"

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"--workers must be at least 1, got {workers}")
        self.workers = int(workers)

    def describe(self) -> str:
        return f"local, {self.workers} process{'es' if self.workers > 1 else ''}"

    def run(self, tasks: Sequence[Task], work: Work, on_result: OnResult) -> list[Task]:
        """``work`` on every task; ``on_result(task, result)`` as each finishes; the lost
        tasks."""
        if self.workers <= 1 or len(tasks) <= 1:
            for task in tasks:
                on_result(task, run_task(work, task.settings, task.seed))
            return []
        return self._run_pool(list(tasks), work, on_result)

    def _run_pool(self, tasks: list[Task], work: Work, on_result: OnResult) -> list[Task]:
        import multiprocessing
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        context = multiprocessing.get_context("spawn")
        queue, lost = list(reversed(tasks)), []
        while queue:
            # a pool per life: a dead process breaks its pool, so the rest go to a new one
            with ProcessPoolExecutor(min(self.workers, len(queue)), mp_context=context) as pool:
                flight: dict = {}
                broken = False
                while (queue and not broken) or flight:
                    while queue and not broken and len(flight) < self.workers:
                        task = queue.pop()
                        job = (work, task.settings, task.seed)
                        flight[pool.submit(_run_task_job, job)] = task
                    finished, _ = wait(flight, return_when=FIRST_COMPLETED)
                    for future in finished:
                        task = flight.pop(future)
                        try:
                            result = future.result()
                        except BrokenProcessPool:
                            lost.append(task)
                            broken = True
                            continue
                        on_result(task, result)
        return lost


class RayExecutor:
    """One Ray task per shift, on a local Ray (``address`` None: started with ``num_cpus``
    CPUs and shut down after the run) or an existing cluster."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None,
                 in_flight: int | None = None) -> None:  # fmt: skip
        self.address = address
        self.num_cpus = num_cpus
        self.in_flight = in_flight  # None: twice the cluster's CPUs
        self._cpus = 0

    def describe(self) -> str:
        where = f"cluster {self.address}" if self.address else "local Ray"
        return f"ray ({where}, {self._cpus or self.num_cpus or '?'} CPUs)"

    def connect(self):
        """Ray, initialised: probe the address, then ``ray.init``; ConnectionError naming the
        address where nothing answers, ImportError saying how to install Ray."""
        ray = import_ray()
        if not ray.is_initialized():
            if self.address not in (None, "auto", "local"):
                probe_address(self.address, PROBE_SECONDS)
            kwargs: dict = dict(include_dashboard=False, log_to_driver=False,
                                configure_logging=False)  # fmt: skip
            if self.address is None:
                kwargs["num_cpus"] = self.num_cpus
                # one thread for numpy and torch in every worker, as in the local processes
                kwargs["runtime_env"] = {"env_vars": {"OMP_NUM_THREADS": "1"}}
                ray.init(**kwargs)
            else:
                kwargs["address"] = self.address
                _join(ray, self.address, kwargs, PROBE_SECONDS)
            self._started = True
        self._cpus = int(ray.cluster_resources().get("CPU", 0))
        if self._cpus < 1:
            raise ConnectionError(f"--ray-address {self.address}: the cluster has no CPUs")
        return ray

    _started = False

    def run(self, tasks: Sequence[Task], work: Work, on_result: OnResult) -> list[Task]:
        """``work`` on every task, as Ray tasks; ``on_result(task, result)`` as each finishes;
        the lost tasks (their worker or node died)."""
        ray = self.connect()
        try:
            return self._run(ray, list(tasks), work, on_result)
        finally:
            if self._started:
                ray.shutdown()
                self._started = False

    def _run(self, ray, tasks: list[Task], work: Work, on_result: OnResult) -> list[Task]:
        from ray.exceptions import RayTaskError

        remote = ray.remote(num_cpus=1, max_retries=0)(_shift_task)
        refs: dict[int, Any] = {}  # one object per section's settings, not one per shift
        limit = self.in_flight or 2 * self._cpus
        queue, lost, flight = list(reversed(tasks)), [], {}
        while queue or flight:
            while queue and len(flight) < limit:
                task = queue.pop()
                key = id(task.settings)
                if key not in refs:
                    refs[key] = ray.put(task.settings)
                flight[remote.remote(work, refs[key], task.seed)] = task
            ready, _ = ray.wait(list(flight), num_returns=1)
            for ref in ready:
                task = flight.pop(ref)
                try:
                    result = ray.get(ref)
                except RayTaskError as error:  # the shift raised: a bug, not a lost worker
                    raise error.as_instanceof_cause() from None
                except ray.exceptions.RayError:  # the worker or its node died
                    lost.append(task)
                    continue
                on_result(task, result)
        return lost


def _join(ray, address: str, kwargs: dict, seconds: float = PROBE_SECONDS) -> None:
    """``ray.init`` on an existing cluster, giving up after about ``seconds`` (Ray's own
    default is 20 s of retries) with one line; Ray's C++ retry warnings, written straight to
    the process's stderr, are kept out of the terminal while it tries."""
    import tempfile

    os.environ.setdefault("RAY_gcs_server_port_wait_time_s", str(max(1, int(seconds))))
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            ray.init(**kwargs)
        except (ConnectionError, RuntimeError) as error:
            failure = error
        else:
            failure = None
        finally:
            os.dup2(saved, 2)
            os.close(saved)
    if failure is not None:
        raise ConnectionError(f"--ray-address {address}: no Ray cluster answers there "
                              f"({failure}; gave up after about {seconds:g} s)") from None


def _shift_task(work: Work, settings, seed: int):
    return run_task(work, settings, seed)


def import_ray():
    """The ``ray`` module, or ImportError saying how to install it (one line)."""
    try:
        import ray
    except ImportError:
        raise ImportError(f"--executor ray needs Ray: {RAY_INSTALL}") from None
    return ray


def probe_address(address: str, timeout: float = PROBE_SECONDS) -> None:
    """ConnectionError unless a gRPC server (what Ray's head and its client server are)
    answers at ``address`` (``host:port`` or ``ray://host:port``) within ``timeout`` seconds:
    ``ray.init`` on an address where nothing answers, or where a socket accepts and never
    replies, waits far longer before it gives up (or for ever)."""
    rest = address.split("://", 1)[-1]
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"--ray-address: {address!r} is not HOST:PORT or ray://HOST:PORT")

    def refuse(reason: str) -> ConnectionError:
        return ConnectionError(f"--ray-address {address}: no Ray cluster answers there "
                               f"({reason})")  # fmt: skip

    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout) as s:
            s.settimeout(timeout)
            s.sendall(HTTP2_PREFACE)
            reply = s.recv(9)
    except TimeoutError:
        raise refuse(f"no reply within {timeout:g} s") from None
    except OSError as error:
        raise refuse(error.strerror or str(error)) from None
    # a gRPC server's first frame is its SETTINGS (type 4); an HTTP/1 server answers in text
    if len(reply) < 4 or reply[3] != 4:
        raise refuse("something answers, but not with gRPC")


# HTTP/2's client connection preface and an empty SETTINGS frame (RFC 9113, 3.4 and 6.5)
HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])


def make_executor(name: str, *, workers: int = 1, address: str | None = None):
    """``local`` or ``ray`` (``address``: an existing cluster; without it a local Ray with
    ``workers`` CPUs); ValueError naming the flag otherwise."""
    if name == "local":
        if address is not None:
            raise ValueError("--ray-address: only with --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        import_ray()
        return RayExecutor(address, num_cpus=None if address else workers)
    raise ValueError(f"--executor: unknown {name!r}; known: local, ray")


def canonical_rows(document: dict) -> str:
    """Every section's rows as canonical JSON (sorted keys, rows by section, seed and planner),
    without the wall-clock fields (:data:`WALL_CLOCK`): what two executors must agree on."""
    import json

    rows = []
    for name, section in sorted(document["sections"].items()):
        for row in section["episodes"]:
            rows.append({"section": name, **{k: v for k, v in row.items() if k not in WALL_CLOCK}})
    rows.sort(key=lambda r: (r["section"], r["seed"], r["planner"]))
    return json.dumps(rows, sort_keys=True, allow_nan=True)

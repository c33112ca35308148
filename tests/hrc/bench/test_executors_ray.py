"""The sweep on a local Ray with 2 workers: the same rows as the local executor, byte for byte;
a killed worker loses only the shifts in flight and ``--resume`` completes the sweep; an address
where nothing answers fails in seconds with one line."""

import json
import os
import signal
import socket
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'forehand[ray]')")

from forehand.cli.main import main  # noqa: E402
from forehand.hrc.bench import executors  # noqa: E402
from forehand.hrc.bench.collab import (  # noqa: E402
    BenchSettings,
    ShiftsLost,
    load_document,
    run_to_file,
)
from forehand.hrc.bench.executors import LocalExecutor, RayExecutor, canonical_rows  # noqa: E402
from forehand.hrc.bench.sweep import sweep_sections  # noqa: E402
from forehand.hrc.cell.layouts import LayoutFamily  # noqa: E402
from forehand.hrc.scenario.shift import ShiftConfig  # noqa: E402

SEEDS = (1_000_000, 1_000_001)


def _sections() -> dict:
    base = BenchSettings(seeds=SEEDS, planners=("reactive", "proactive:knowable"), references=(),
                         shift=ShiftConfig(units=1, max_seconds=40.0),
                         family=LayoutFamily(kinds=("row",), workpieces=(4, 4)))  # fmt: skip
    return sweep_sections(base, [("safety", ("pfl", "ssm"))])  # 2 cells x 2 shifts


def test_a_ray_address_that_does_not_answer_is_one_line_and_quick(capsys, tmp_path, monkeypatch):
    # first in the file: before the module's local Ray is started (a started Ray is used as is)
    assert not ray.is_initialized()
    monkeypatch.setattr(executors, "PROBE_SECONDS", 1.0)
    out = tmp_path / "x.json"
    with socket.socket() as silent:  # accepts (the kernel does) and never replies
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        address = "127.0.0.1:%d" % silent.getsockname()[1]
        began = time.monotonic()
        code = main(["bench", "collab", "--seeds", "1000000", "--planners", "reactive",
                     "--references", "none", "--units", "1", "--executor", "ray",
                     "--ray-address", address, "--json", str(out)])  # fmt: skip
    assert code == 2 and time.monotonic() - began < 5
    err = capsys.readouterr().err
    assert err == (f"forehand bench: error: --ray-address {address}: no Ray cluster answers "
                   "there (no reply within 1 s)\n")  # fmt: skip
    assert not out.exists()


@pytest.fixture(scope="module")
def local_ray():
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False,
             runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})  # fmt: skip
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory):
    """The sweep on the default executor: 2 local processes."""
    path = tmp_path_factory.mktemp("local") / "local.json"
    return canonical_rows(run_to_file(_sections(), path, executor=LocalExecutor(2)))


def test_ray_and_local_processes_give_the_same_rows_byte_for_byte(local_ray, local_rows, tmp_path):
    path = tmp_path / "ray.json"
    document = run_to_file(_sections(), path, executor=RayExecutor())
    assert canonical_rows(document) == local_rows
    assert canonical_rows(load_document(path)) == local_rows  # the file holds the same
    rows = json.loads(local_rows)
    assert len(rows) == 2 * 2 * 2 and {r["section"] for r in rows} == {"safety=pfl", "safety=ssm"}


def _executing_worker(timeout: float = 2.0) -> int | None:
    """The pid of a Ray worker running a shift now (its title is the task's name), or None
    when none is within ``timeout`` (the shift in flight finished while we looked)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                title = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if title.startswith(b"ray::_shift_task"):
                return int(entry.name)
        time.sleep(0.05)
    return None


def test_a_killed_worker_loses_only_its_shift_and_resume_completes(local_ray, local_rows,
                                                                   tmp_path):  # fmt: skip
    path = tmp_path / "sweep.json"
    finished, killed = [], []

    def kill_one(section, result):
        finished.append((section, result.seed))
        # mid-sweep: after a shift, the worker running another. On a loaded machine the shift
        # in flight may end while we look (the next is submitted only after this returns):
        # then the next finished shift tries again.
        pid = None if killed else _executing_worker()
        if pid is not None:
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    with pytest.raises(ShiftsLost) as error:
        run_to_file(_sections(), path, executor=RayExecutor(in_flight=2), progress=kill_one)
    lost = error.value.lost
    assert len(killed) == 1 and len(lost) == 1  # only the shift the killed worker was running
    assert set(lost).isdisjoint(finished) and len(finished) == 3
    assert str(error.value).startswith(f"1 shift lost (a worker died): {lost[0][0]} seed "
                                       f"{lost[0][1]}; the others are in {path}")  # fmt: skip
    saved = load_document(path)  # every finished shift is in the file, no summaries yet
    assert sum(len(s["episodes"]) for s in saved["sections"].values()) == 3 * 2
    assert all(s["summary"] is None for s in saved["sections"].values())
    redone = []
    document = run_to_file(_sections(), path, executor=RayExecutor(), resume=True,
                           progress=lambda section, result: redone.append((section, result.seed)))
    assert redone == lost
    assert canonical_rows(document) == local_rows


def test_the_probe_passes_a_real_ray_head(local_ray):
    address = local_ray.get_runtime_context().gcs_address
    executors.probe_address(address, timeout=2.0)  # a gRPC server: no error

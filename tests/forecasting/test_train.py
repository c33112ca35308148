"""Training on the tiny FHP dataset: it runs, logs, checkpoints, resumes exactly."""

import json
import math

import pytest
import torch

from forehand.forecasting.train import (
    learning_rate,
    load_checkpoint,
    parameter_groups,
    train,
    with_overrides,
)
from forehand.forecasting.train_config import TrainConfig


@pytest.fixture
def tiny_config(synthetic_dataset) -> TrainConfig:
    return with_overrides(
        TrainConfig(),
        data={"root": str(synthetic_dataset.root), "num_frames": 4},
        model={"preset": "XXS", "drop_path_rate": 0.1, "normalise_targets": True},
        optim={"epochs": 3, "warmup_epochs": 1.0, "batch_size": 4, "accumulation_steps": 2},
        transform={"input_size": 64, "short_side": 64},
        run={"early_stopping_patience": None},
    )


@pytest.fixture
def one_thread():
    """Multi-threaded CPU kernels may sum in another order from run to run; one thread does not."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_resume_after_a_kill_ends_with_the_same_weights(tiny_config, tmp_path, one_thread):
    """1 epoch + resume for 2 more equals 3 epochs straight, log included.

    Bit for bit on one thread in practice; the tolerance (far below the effect of a lost RNG
    state, optimizer state or schedule step, all >= 1e-4 here) keeps the test immune to
    floating-point summation order.
    """
    train(tiny_config, tmp_path / "straight", progress=False)
    train(tiny_config, tmp_path / "killed", stop_after_epochs=1, progress=False)
    train(tiny_config, tmp_path / "killed", resume=True, progress=False)
    straight = load_checkpoint(tmp_path / "straight" / "last.pt")
    resumed = load_checkpoint(tmp_path / "killed" / "last.pt")
    assert straight["epoch"] == resumed["epoch"] == 3
    for key, value in straight["model"].items():
        torch.testing.assert_close(value, resumed["model"][key], rtol=1e-5, atol=1e-6, msg=key)
    logs = [
        (tmp_path / run / "metrics.jsonl").read_text().splitlines()
        for run in ("straight", "killed")
    ]
    assert [json.loads(line)["L_MDisp"] for line in logs[0]] == pytest.approx(
        [json.loads(line)["L_MDisp"] for line in logs[1]], rel=1e-5
    )


def test_run_folder_holds_config_log_and_checkpoints(tiny_config, tmp_path):
    """A run writes config.toml, one log line per epoch with val metrics, last.pt and best.pt."""
    train(with_overrides(tiny_config, optim={"epochs": 2}), tmp_path / "run", progress=False)
    run = tmp_path / "run"
    assert TrainConfig.from_toml(run / "config.toml") == with_overrides(
        tiny_config, optim={"epochs": 2}
    )
    lines = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [line["epoch"] for line in lines] == [1, 2]
    assert all(math.isfinite(line["loss"]) and "Total" in line for line in lines)
    assert load_checkpoint(run / "best.pt")["val"]["Total"] > 0


def test_existing_run_is_never_overwritten(tiny_config, tmp_path):
    """Training into a folder that holds a run refuses unless resuming."""
    config = with_overrides(tiny_config, optim={"epochs": 1})
    train(config, tmp_path / "run", progress=False)
    with pytest.raises(FileExistsError, match="--resume"):
        train(config, tmp_path / "run", progress=False)


def test_resume_with_other_settings_is_refused(tiny_config, tmp_path):
    """Resuming with a changed config names the config file."""
    train(with_overrides(tiny_config, optim={"epochs": 1}), tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="config.toml"):
        train(
            with_overrides(tiny_config, optim={"epochs": 1, "lr": 0.5}),
            tmp_path / "run",
            resume=True,
        )


def test_learning_rate_warms_up_then_decays_to_min():
    """Linear warm-up reaches lr at the last warm-up step; cosine ends at min_lr."""
    assert learning_rate(0, 100, 10, 1e-3, 1e-6) == pytest.approx(1e-4)
    assert learning_rate(9, 100, 10, 1e-3, 1e-6) == pytest.approx(1e-3)
    assert learning_rate(100, 100, 10, 1e-3, 1e-6) == pytest.approx(1e-6)
    assert learning_rate(55, 100, 10, 1e-3, 0.0) == pytest.approx(0.5e-3)


def test_no_weight_decay_on_norms_and_biases():
    """Every 1-d parameter (norm weights, biases) is in the group without decay."""
    from forehand.forecasting.model import make_model

    decay, no_decay = parameter_groups(make_model("XXS"), 0.05)
    assert decay["weight_decay"] == 0.05 and no_decay["weight_decay"] == 0.0
    assert all(p.ndim > 1 for p in decay["params"]) and all(p.ndim <= 1 for p in no_decay["params"])


def test_torchrun_with_two_processes_trains_and_checkpoints(synthetic_dataset, tmp_path):
    """Two CPU processes (gloo) under torchrun train one epoch and write one run folder."""
    import os
    import subprocess
    import sys

    run = tmp_path / "ddp"
    command = [
        sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
        "-m", "forehand.cli.main", "fhp", "train", "--data", str(synthetic_dataset.root),
        "--out", str(run), "--set", 'model.preset="XXS"', "--set", "optim.epochs=1",
        "--set", "optim.warmup_epochs=0", "--set", "optim.batch_size=2",
        "--set", "transform.input_size=64", "--set", "transform.short_side=64",
        "--set", "data.num_frames=4",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.count("1 epochs") == 1  # only rank 0 reports
    assert load_checkpoint(run / "last.pt")["epoch"] == 1
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 1

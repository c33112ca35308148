"""HandForecaster on the CPU: parameters, GMACs, inference latency, training throughput, memory.

    python benchmarks/forecaster_speed.py [--presets XXS XS S B] [--sizes 224 320]
                                          [--frames 8] [--repeats 5] [--no-train] [--quick]

Per preset and clip size (8 frames, square): GMACs (counted layer by layer on the meta device),
the median forward latency at batch 1 (eval, torch.inference_mode, after two warm-up calls) and
the training throughput at batch 2 (forward + backward + AdamW step, median step after two
warm-up steps). Every measurement runs in its own interpreter so that its peak memory is its
own: the peak RSS (Linux VmHWM, reset through /proc/self/clear_refs just before the model is
built) above the RSS at that moment, i.e. weights, activations and, in training, gradients and
optimiser state. Default sizes: 96, 128, 224, 320 for the small presets (XXS, XS), 224 and 320
for S and B. The default run takes about 5 minutes on 2 cores (B training at 320: about 9 s a
step, 5 GiB). --quick is a smoke run (XXS and XS at 96 and 128, 3 repeats) that writes no file.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

SMALL_SIZES = (96, 128, 224, 320)
LARGE_SIZES = (224, 320)
TRAIN_BATCH = 2
WARMUP = 2  # untimed calls first: allocator and oneDNN primitive caches fill


def _status_kib(field: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise OSError(f"no {field} in /proc/self/status")


def _reset_peak() -> int:
    """Start a new peak-RSS window (Linux clear_refs); returns the RSS now (KiB)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # resets VmHWM to the current RSS
    except OSError:
        pass  # the peak then counts from interpreter start: an upper bound
    return _status_kib("VmRSS")


def _peak_kib() -> int:
    try:
        return _status_kib("VmHWM")
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux


def worker(preset: str, frames: int, size: int, mode: str, repeats: int) -> dict[str, float]:
    """One measurement in this interpreter: median seconds per call and peak memory (MiB)."""
    import torch

    from forehand.forecasting.model import make_model

    torch.manual_seed(0)
    base = _reset_peak()
    model = make_model(preset)
    times = []
    if mode == "infer":
        model.eval()
        x = torch.randn(1, 3, frames, size, size)
        with torch.inference_mode():
            for i in range(repeats + WARMUP):
                t = time.perf_counter()
                model(x)
                if i >= WARMUP:
                    times.append(time.perf_counter() - t)
    else:
        model.train()
        optimiser = torch.optim.AdamW(model.parameters(), lr=1e-4)
        x = torch.randn(TRAIN_BATCH, 3, frames, size, size)
        for i in range(repeats + WARMUP):
            t = time.perf_counter()
            out = model(x)
            loss = out["regression"].square().mean() + out["existence_logits"].sigmoid().mean()
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            if i >= WARMUP:
                times.append(time.perf_counter() - t)
    return {"seconds": statistics.median(times), "peak_mib": (_peak_kib() - base) / 1024}


def measure(preset: str, frames: int, size: int, mode: str, repeats: int) -> dict[str, float]:
    """Run ``worker`` in a fresh interpreter and read its JSON answer."""
    args = [sys.executable, __file__, "--worker", preset, str(frames), str(size), mode]
    out = subprocess.run(args + [str(repeats)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def macs_and_params(preset: str, frames: int, size: int) -> tuple[float, float]:
    import torch

    from forehand.forecasting.flops import count_macs
    from forehand.forecasting.model import count_parameters, make_model

    with torch.device("meta"):
        model = make_model(preset)
    return count_macs(model, (1, 3, frames, size, size)) / 1e9, count_parameters(model) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--presets", nargs="+", default=["XXS", "XS", "S", "B"])
    parser.add_argument("--sizes", nargs="+", type=int, help="square frame sizes, all presets")
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per measurement")
    parser.add_argument("--no-train", action="store_true", help="skip training throughput")
    parser.add_argument("--quick", action="store_true", help="smoke run, writes no file")
    parser.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    from _results import parse_args

    args = parse_args(parser)
    if args.worker:
        preset, frames, size, mode, repeats = args.worker
        print(json.dumps(worker(preset, int(frames), int(size), mode, int(repeats))))
        return
    if args.quick:
        args.presets, args.sizes, args.repeats = ["XXS", "XS"], [96, 128], 3
    import torch

    from forehand.forecasting.uniformer import PRESETS

    sections = []
    for preset in args.presets:
        if preset not in PRESETS:
            parser.error(f"unknown preset {preset!r}; known presets: {', '.join(PRESETS)}")
        sizes = args.sizes or (SMALL_SIZES if preset in ("XXS", "XS") else LARGE_SIZES)
        rows = []
        for size in sizes:
            gmacs, params = macs_and_params(preset, args.frames, size)
            infer = measure(preset, args.frames, size, "infer", args.repeats)
            train = None
            if not args.no_train:
                train = measure(preset, args.frames, size, "train", max(3, args.repeats))
            rows.append((size, gmacs, infer, train))
            clips = f"{TRAIN_BATCH / train['seconds']:.2f} clips/s" if train else "skipped"
            print(
                f"{preset:>3} {args.frames}x{size}: {gmacs:7.2f} GMACs  "
                f"{infer['seconds'] * 1e3:9.1f} ms  {clips}",
                flush=True,
            )
        sections.append(_table(preset, params, args.frames, rows))
    body = "\n\n".join(sections) + (
        f"\n\ntorch {torch.__version__}, {torch.get_num_threads()} threads. Latency: median of "
        f"{args.repeats} forward calls at batch 1 (eval, inference_mode) after two warm-ups. "
        f"Training: batch {TRAIN_BATCH}, forward + backward + AdamW step, median of "
        f"{max(3, args.repeats)} steps after two warm-ups (preset drop path). Peak memory: "
        f"peak RSS of a fresh interpreter above its RSS just before the model was built. "
        f"GMACs: convolutions, linear layers and the attention matmuls (2 N^2 C per global "
        f"block); norms and activations not counted (published: S 17.6 / 42.8, B 40.1 / 99.2 "
        f"at 8x224 / 8x320)."
    )
    print("\n" + body)
    if args.quick:
        print("\n--quick: no results file written")
        return
    from _results import write_report

    write_report("forecaster_speed", "HandForecaster (UniFormer) speed on the CPU", body)


def _table(preset: str, params: float, frames: int, rows: list) -> str:
    lines = [
        f"### {preset}: {params:.2f} M parameters",
        "",
        "| clip | GMACs | latency, batch 1 (ms) | peak memory, inference (MiB) "
        f"| training, batch {TRAIN_BATCH} (clips/s) | peak memory, training (MiB) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for size, gmacs, infer, train in rows:
        clips = f"{TRAIN_BATCH / train['seconds']:.2f}" if train else "skipped"
        train_mem = f"{train['peak_mib']:.0f}" if train else "skipped"
        lines.append(
            f"| {frames}x{size}x{size} | {gmacs:.2f} | {infer['seconds'] * 1e3:.1f} "
            f"| {infer['peak_mib']:.0f} | {clips} | {train_mem} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()

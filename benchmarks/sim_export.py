"""Simulated FHP export: rendered frames/s and exported samples per minute, per frame size.

    python benchmarks/sim_export.py [--episodes 2] [--seconds 10] [--sizes 160x120 320x240]
                                    [--quick]

Per size, ``export_fhp`` writes ``--episodes`` episodes of ``--seconds`` each (MuJoCo overhead
camera rendered on the CPU through EGL / llvmpipe, robot touring inspection poses, the default
loop stride of 15 frames) into a temporary folder. Reported: rendering alone in frames per
second of rendering time, the whole export (motion, rendering, H.264 encoding of every 60-frame
clip, annotations) in simulated frames per second and exported samples (contact + loop) per
minute, and the share of the time spent rendering. --quick (one 5 s episode per size) writes
no file.
"""

from __future__ import annotations

import argparse
import tempfile

from _results import parse_args, write_report


def measure(size: tuple[int, int], episodes: int, seconds: float) -> dict[str, float]:
    from forehand.hrc.sim.export import ExportConfig, export_fhp

    config = ExportConfig(width=size[0], height=size[1], episode_seconds=seconds)
    with tempfile.TemporaryDirectory() as out:
        report = export_fhp(out, episodes, seed=0, config=config, progress=False)
    samples = sum(report.samples.values()) + sum(report.loop_samples.values())
    return {
        "render_fps": report.frames_per_second,
        "export_fps": report.frames_rendered / report.total_seconds,
        "samples": samples,
        "samples_per_minute": report.samples_per_minute,
        "render_share": report.render_seconds / report.total_seconds,
        "seconds": report.total_seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--sizes", nargs="+", default=["160x120", "320x240"])
    parser.add_argument("--quick", action="store_true")
    args = parse_args(parser)
    episodes, seconds = (1, 5.0) if args.quick else (args.episodes, args.seconds)
    table = [
        "| size | render frames/s | export frames/s | samples | samples/min | render share "
        "| wall s |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for text in args.sizes:
        width, height = (int(v) for v in text.lower().split("x"))
        r = measure((width, height), episodes, seconds)
        table.append(
            f"| {width}x{height} | {r['render_fps']:.1f} | {r['export_fps']:.1f} | "
            f"{r['samples']:.0f} | {r['samples_per_minute']:.0f} | {r['render_share']:.0%} | "
            f"{r['seconds']:.1f} |"
        )
        print(table[-1], flush=True)
    body = "\n".join(
        [
            f"{episodes} episodes of {seconds:g} s per size (30 fps, every frame rendered once, "
            "loop stride 15 frames), MuJoCo EGL on the CPU.",
            "",
            *table,
        ]
    )
    print(body)
    if not args.quick:
        write_report("sim_export", "Simulated FHP export speed", body)


if __name__ == "__main__":
    main()

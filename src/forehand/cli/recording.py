"""``forehand recording``: session recordings (.mcap, ``forehand run`` writes them) for other tools.

``export SESSION.mcap --ros2 OUT`` writes a ROS 2 bag of standard messages
(:func:`forehand.hrc.recording.ros2_bag.export_ros2_bag`); rosbags is imported only when it runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    recording = commands.add_parser(
        "recording",
        help="session recordings (.mcap) for other tools: ROS 2 bags",
        description="Session recordings (.mcap, forehand run writes them) for other tools.",
    )
    sub = recording.add_subparsers(dest="recording_command", metavar="COMMAND", required=True)
    p = sub.add_parser(
        "export",
        help="a recording as a ROS 2 bag of standard messages",
        description="Write a session recording as a ROS 2 bag (a folder) that ros2 bag play "
        "reads on Humble and Jazzy: the camera (sensor_msgs CompressedImage and CameraInfo), the "
        "palms (geometry_msgs PoseArray on /hands/left and /hands/right), the forecasts and the "
        "cell (visualization_msgs MarkerArray), the arm (sensor_msgs JointState, tf), the camera "
        "and robot base (tf_static), the supervisor's events (/rosout) and latencies "
        "(/diagnostics). Bag times are the session's clock from 0: play with --clock.",
    )
    p.add_argument("recording", type=Path, help="session recording (.mcap)")
    p.add_argument("--ros2", type=Path, required=True, metavar="OUT", help="bag folder to write")
    p.add_argument("--storage", choices=("sqlite3", "mcap"), default="sqlite3",
                   help="the bag's storage: sqlite3 (default; plays on Humble and Jazzy as "
                        "installed) or mcap (Jazzy's default; Humble needs "
                        "ros-humble-rosbag2-storage-mcap)")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace a bag already there")
    p.set_defaults(run=run_export)


def run_export(args: argparse.Namespace) -> int:
    try:
        from forehand.hrc.recording.ros2_bag import export_ros2_bag
    except ModuleNotFoundError as error:
        if error.name != "rosbags":
            raise
        raise ImportError("ROS 2 bags need rosbags: pip install -e '.[cell]'") from None

    report = export_ros2_bag(args.recording, args.ros2, storage=args.storage,
                             overwrite=args.overwrite)  # fmt: skip
    total = sum(report.messages.values())
    print(f"wrote {report.path} ({report.storage}, {total} messages in "
          f"{len(report.messages)} topics)")  # fmt: skip
    for topic, count in report.messages.items():
        print(f"  {topic}: {count}")
    if report.not_exported:
        print(f"not exported (no standard message): {', '.join(report.not_exported)}")
    if report.truncated:
        print(f"note: {args.recording} ends early (its recorder did not finish); the bag holds "
              "everything up to the cut")  # fmt: skip
    return 0

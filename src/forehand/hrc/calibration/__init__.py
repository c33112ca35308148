"""Calibrating the real cell with a ChArUco board: the camera's intrinsics and lens distortion,
the camera's pose over the table, and the robot base's pose in the table frame.

One concept per module: :mod:`.board` (the board's geometry and its printable image),
:mod:`.detect` (corners in an image), :mod:`.intrinsics`, :mod:`.placement` (where the board
lies on the table), :mod:`.table_pose`, :mod:`.robot_base` (Kabsch fit of touched points),
:mod:`.tcp_points` (typed-in or RTDE-read tool positions), :mod:`.render` (synthetic board
images of a known pose, for tests and checks) and :mod:`.write` (the workcell TOML update).
OpenCV is imported inside the functions that need it, so importing this package never does.
"""

"""Shared set-up of the workcell tests: headless rendering through EGL, whatever imports first."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # must precede the first `import mujoco`

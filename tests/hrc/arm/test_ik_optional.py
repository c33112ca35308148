"""ur_analytic_ik is needed only to solve poses: planning and safety import without it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

# Blocking the module in sys.modules makes every `import ur_analytic_ik` fail, as on a machine
# without the sim extra. Each module is imported in this fresh interpreter.
SCRIPT = textwrap.dedent(
    """
    import importlib, sys
    sys.modules["ur_analytic_ik"] = None
    for name in (
        "forehand.hrc.arm.ik",
        "forehand.hrc.arm.travel",
        "forehand.hrc.planning.occupancy",
        "forehand.hrc.planning.planners",
        "forehand.hrc.planning.rollout",
        "forehand.hrc.safety.supervisor",
        "forehand.hrc.safety.clearance",
    ):
        importlib.import_module(name)
    heavy = sorted(m for m in ("torch", "mujoco") if m in sys.modules)
    print("heavy:", ",".join(heavy) or "none")
    import numpy as np
    from forehand.hrc.arm.ik import ik_solutions
    from forehand.hrc.cell.workcell import RobotConfig
    try:
        ik_solutions(np.eye(4), RobotConfig())
    except ImportError as error:
        print("solve:", error)
    """
)


def test_planning_and_safety_import_without_ur_analytic_ik():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "heavy: none"  # nor torch nor mujoco come in with them
    assert lines[1].startswith("solve: solving the UR10e's inverse kinematics needs ur_analytic_ik")
    assert "pip install 'forehand[sim]'" in lines[1]

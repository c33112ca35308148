"""Peer TSPTW solvers behind forehand's ``solve`` signature, returning the same ``Result``.

Optional: PyVRP and OR-Tools are imported only when an adapter runs
(``pip install 'forehand[peers]'``). Every returned plan is forehand's exact evaluation of the
peer's tour in the instance's original units, so costs and feasibility compare across solvers.
"""

from ._common import INSTALL_HINT
from .ortools_adapter import solve_ortools
from .pyvrp_adapter import solve_pyvrp

__all__ = ["INSTALL_HINT", "solve_ortools", "solve_pyvrp"]

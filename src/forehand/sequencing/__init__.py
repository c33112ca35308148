"""Task sequencing: TSPTW and D-TSPTW data, readers, evaluation, GVNS and DynamicVNS."""

from .dynamic import Cycle, DynamicInstance
from .params import GVNSParams
from .plan import Plan, evaluate
from .problem import ProblemData
from .read import InstanceFormatError, read
from .result import Result
from .solve import solve

__all__ = [
    "Cycle",
    "DynamicInstance",
    "GVNSParams",
    "InstanceFormatError",
    "Plan",
    "ProblemData",
    "Result",
    "evaluate",
    "read",
    "solve",
]

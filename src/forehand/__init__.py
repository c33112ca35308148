"""forehand: proactive human-robot collaboration.

Parts (shared/DESIGN.md): ``forehand.sequencing`` (TSPTW / D-TSPTW solvers, numpy + numba),
``forehand.forecasting`` (hand forecasting, torch) and ``forehand.hrc`` (the application).
"""

__version__ = "0.1.0"

"""Error estimates of a run: the extrapolation maths and how each run and study gets its number.

* :mod:`.extrapolation`: Richardson (observed order), the two-level estimate (assumed order) and
  the least-squares fit over four or more levels with an uncertainty. NumPy only.
* :mod:`.run`: which quantity, which method, the labels stored with a result, and the two-level
  estimate of a single run (solved again on a coarser mesh by the pipeline's solver).

Nothing here imports DOLFINx: the pipeline hands its solver in.
"""

from .extrapolation import (P_MAX, P_MIN, Richardson, extrapolate, least_squares,  # noqa: F401
                            richardson)
from .run import *  # noqa: F401,F403
from .run import __all__ as _run_all

__all__ = ["P_MAX", "P_MIN", "Richardson", "extrapolate", "least_squares", "richardson",
           *_run_all]

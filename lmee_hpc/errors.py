"""Typed failures. Every error a run can end with carries a failure class (the table
in docs/guide/results.md says what each means for a user).

Each subclass also inherits the builtin exception it is closest to, so callers that only know
Python's hierarchy (``except ValueError``) still catch it.
"""

from __future__ import annotations


class LmeeError(Exception):
    """Base of every lmee_hpc error. ``failure_class`` is what the store records."""

    failure_class = "INTERNAL"

    def __init__(self, message: str, **context):
        super().__init__(message)
        self.message = message
        #: Machine-readable details (step, λ, iteration counts, the parameter at fault, ...).
        self.context = context

    def __str__(self) -> str:
        return f"{self.failure_class}: {self.message}"


class SpecInvalid(LmeeError, ValueError):
    """A spec that cannot describe a valid run (rejected at submit time)."""

    failure_class = "SPEC_INVALID"


class GeometryInvalid(LmeeError, ValueError):
    """Droplet geometry that cannot be built: linked droplets that do not touch, no path between
    the end faces, overlap so deep the shape degenerates. ``context['parameter']`` names the input."""

    failure_class = "GEOMETRY_INVALID"


class NotPercolating(LmeeError, ValueError):
    """No liquid-metal path joins x = 0 to x = L (for random scenes this is a result, not an error)."""

    failure_class = "NOT_PERCOLATING"


class MeshFailed(LmeeError, RuntimeError):
    """gmsh failed, or a volume check after a boolean or after meshing did not hold."""

    failure_class = "MESH_FAILED"


class NewtonDiverged(LmeeError, RuntimeError):
    """The load step could not be converged even at the smallest allowed increment."""

    failure_class = "NEWTON_DIVERGED"


class ElementInverted(LmeeError, RuntimeError):
    """det F ≤ 0 somewhere in a converged state: the mesh folded over."""

    failure_class = "ELEMENT_INVERTED"


class LinearSolverFailed(LmeeError, RuntimeError):
    """A linear solve (MUMPS, CG/AMG) did not converge or hit a zero pivot."""

    failure_class = "LINEAR_SOLVER_FAILED"


class QualityCheckFailed(LmeeError, RuntimeError):
    """A converged state fails a physical quality check (LM volume not kept, LM pressure not
    uniform, a NaN in a result)."""

    failure_class = "QUALITY_CHECK_FAILED"


class RunTimeout(LmeeError, TimeoutError):
    """The run exceeded its wall-time budget."""

    failure_class = "TIMEOUT"


class Cancelled(LmeeError, RuntimeError):
    """The run was cancelled or its worker was asked to stop (SIGTERM)."""

    failure_class = "CANCELLED"


FAILURE_CLASSES = tuple(
    c.failure_class
    for c in (LmeeError, SpecInvalid, GeometryInvalid, NotPercolating, MeshFailed, NewtonDiverged,
              ElementInverted, LinearSolverFailed, QualityCheckFailed, RunTimeout, Cancelled)
)

"""Inverse design over the queue: ``lmee optimize SPEC`` finds the free parameters of a family
that give a target gauge factor (or ΔΩ/Ω0, or the smallest |G|). Every candidate is an ordinary
run of the optimisation's job; the optimiser is rebuilt from the database on every round.

Modules: :mod:`~lmee_hpc.optimize.spec` (the spec), :mod:`~lmee_hpc.optimize.candidates` (the
geometry check of a proposal), :mod:`~lmee_hpc.optimize.history` (the state in the database, the
answer with its error), :mod:`~lmee_hpc.optimize.driver` (the loop; imports Optuna and SciPy).
"""

from .spec import OptimizeSpec, load_optimize, optimize_from_data, optimize_schema

__all__ = ["OptimizeSpec", "load_optimize", "optimize_from_data", "optimize_schema"]

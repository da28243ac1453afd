"""Tables and plots from the store: resistance curves (:mod:`.curves`) and gauge factor against
tortuosity γ (:mod:`.gamma`). matplotlib (Agg) is imported inside the functions; nothing here
imports MPI, PETSc or DOLFINx."""

from .curves import curves_report
from .gamma import gamma_report

__all__ = ["curves_report", "gamma_report"]

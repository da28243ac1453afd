"""Tables and plots from the store: resistance curves (:mod:`.curves`) and gauge factor against
tortuosity γ (:mod:`.gamma`), sample-scale G against φ and γ_path (:mod:`.sample`). matplotlib (Agg) is imported inside the functions; nothing here
imports MPI, PETSc or DOLFINx."""

from .curves import curves_report
from .gamma import gamma_report
from .sample import sample_report

__all__ = ["curves_report", "gamma_report", "sample_report"]

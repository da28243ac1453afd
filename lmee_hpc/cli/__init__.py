"""The ``lmee`` command line (Typer). Commands are thin; heavy imports live inside their bodies,
so ``lmee status`` and ``lmee query`` never load MPI, PETSc or DOLFINx.

Exit codes:

=====  =========================================================================
0      success
1      runs ended FAILED or CANCELLED (``lmee run``), or a worker error
2      usage error, invalid job spec or invalid ``--where`` expression
3      database error: unreachable, its driver not installed, or a schema revision other than
       this lmee's (an older one: ``lmee db upgrade``)
4      a job or run reference matched nothing
143    the worker was stopped by SIGTERM/SIGINT (its run went back to the queue)
=====  =========================================================================
"""

from __future__ import annotations


def get_app():
    """The Typer application with every command registered."""
    from . import commands, db, export, inspect, network, optimize, report  # noqa: F401 - registers the commands
    from . import slurm  # noqa: F401 - lmee slurm
    from .app import app

    return app


def main() -> None:
    """Entry point of the ``lmee`` console script."""
    get_app()()


__all__ = ["get_app", "main"]

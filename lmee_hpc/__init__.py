"""lmee_hpc: electromechanics of liquid-metal-embedded elastomers, as a batch HPC service.

Layers (each a subpackage): ``spec`` (typed inputs), ``geometry`` (droplet centres, graphs, γ),
``mesh`` (gmsh → DOLFINx), ``physics`` (mechanics, electrostatics, load stepping), ``pipeline``
(one run), ``network`` (sample-scale resistor networks, no DOLFINx), ``store`` (SQL + HDF5,
queue), ``worker``, ``report``, ``cli``.
"""

__version__ = "0.1.0"

#: Version of the result record layout; part of every run's identity hash. 2: every neck is
#: rounded by default (mesh.neck_fillet = 0.15 R) and a_min defaults to 0.3 R.
RESULT_FORMAT_VERSION = 2

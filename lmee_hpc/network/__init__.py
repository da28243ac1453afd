"""Network model of a sample: droplets as nodes, necks as resistors, Kirchhoff's laws.

Never imports dolfinx: a 10⁶-droplet sample needs NumPy, SciPy and pyamg only. Modules:
:mod:`.graph` (Boolean placement, links, contacts, path), :mod:`.law` (link laws),
:mod:`.kirchhoff` (the linear solve), :mod:`.model` (one run → :class:`~lmee_hpc.result.RunResult`),
:mod:`.fit` (laws from calibration runs), :mod:`.store` (laws in the database),
:mod:`.percolation` (threshold and exponent checks).
"""

from .graph import Network, boolean_placement, build_network
from .kirchhoff import solve
from .law import AffineLaw, LinkLaw, TableLaw, eshelby_gauge, law_from_dict
from .model import run_network

__all__ = ["AffineLaw", "LinkLaw", "Network", "TableLaw", "boolean_placement", "build_network",
           "eshelby_gauge", "law_from_dict", "run_network", "solve"]

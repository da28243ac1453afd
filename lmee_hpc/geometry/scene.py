"""The geometric scene handed from :mod:`lmee_hpc.geometry` to :mod:`lmee_hpc.mesh`.

All lengths are in units of the droplet radius R (the mesher works in these units; the physics
scales coordinates by R in metres afterwards, so gmsh's absolute tolerances never see 1e-6).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PathStats:
    """Statistics of the electrode-to-electrode path of least resistance (computed the same
    way for every family).

    Attributes:
        nodes: droplet indices along the path, from the droplet cut by x = 0 to the one cut by x = L.
        gamma_path: Σ|Δx| / Σ|Δ⊥| over the path's links (∞ for a straight path).
        tortuosity: path length / L (centre-to-centre polyline, end droplets at the faces).
        n_necks: number of necks (links) on the path.
        neck_radii: neck radius of each link on the path, in R.
        backbone: droplet indices of the current-carrying backbone (dead ends removed).
    """

    nodes: tuple[int, ...]
    gamma_path: float
    tortuosity: float
    n_necks: int
    neck_radii: tuple[float, ...]
    backbone: tuple[int, ...] = ()


@dataclass(frozen=True)
class AdjustedPair:
    """A pair moved by the near-tangent rule: distance before and after, in R."""

    i: int
    j: int
    distance_before: float
    distance_after: float
    reason: str  # "neck below a_min" | "gap below g_min"


@dataclass(frozen=True)
class NetworkStats:
    """Connectivity of a random cluster (all placed droplets, before any selection).

    Attributes:
        centres: (n, 3) centres of every placed droplet, in R.
        radii: (n,) their radii, in R.
        phi_target: requested LM volume fraction of the composite region.
        phi_achieved: LM volume fraction of the composite region, from the exact union volume.
        spanning: indices of droplets in clusters touching both end faces.
        backbone: indices of the current-carrying backbone (dead ends and side clusters removed).
        coordination_number: mean number of overlapping neighbours per droplet (all droplets).
        coordination_backbone: the same within the backbone (nan if there is none).
        backbone_fraction: |backbone| / n.
        rejected: candidate positions rejected during placement (near-tangent, hard core, ...).
        removed: droplets dropped after placement because others cover them entirely.
    """

    centres: np.ndarray
    radii: np.ndarray
    phi_target: float
    phi_achieved: float
    spanning: tuple[int, ...]
    backbone: tuple[int, ...]
    coordination_number: float
    coordination_backbone: float
    backbone_fraction: float
    rejected: int = 0
    removed: int = 0


@dataclass(frozen=True)
class Scene:
    """Droplets in a box, in units of R.

    Attributes:
        family: geometry family name.
        centres: (n, 3) droplet centres; empty for the cylinder family.
        radii: (n,) droplet radii.
        box_lo, box_hi: box corners; box_lo[0] = 0 and box_hi[0] = L.
        cylinder_radius: radius of the LM cylinder (cylinder family only), else None.
        links: (m, 2) index pairs of overlapping droplets (computed from the centres).
        family_gamma: the family's own γ (math.inf for straight families, nan for custom/random).
        path: path statistics (None for the cylinder).
        adjusted: pairs moved by the near-tangent rule.
        mirror: mirror planes of the scene through the box centre-line, subset of ("y", "z"):
            "z" means the scene is invariant under z → −z (plane z = 0), likewise "y".
        percolates: whether a chain of droplets joins x = 0 to x = L. Only random scenes can be
            False (a result, not an error); then ``path`` is None.
        network: connectivity of all placed droplets (random family only), else None.
        terminals: electrodes inside the droplets instead of the end faces (link-law
            calibration scenes, :mod:`.pair`): two entries, each "face" (the LM on x = 0, or on
            x = L for the second) or (centre, radius, normal): the LM within that droplet on
            the side of the plane through its centre that the normal points to; () means the
            end faces.
        g_min: smallest gap between droplets the scene allows (the near-tangent rule), in R; the
            neck rims keep it too.
    """

    family: str
    centres: np.ndarray
    radii: np.ndarray
    box_lo: np.ndarray
    box_hi: np.ndarray
    cylinder_radius: float | None = None
    links: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    family_gamma: float = float("nan")
    path: PathStats | None = None
    adjusted: tuple[AdjustedPair, ...] = ()
    mirror: tuple[str, ...] = ()
    percolates: bool = True
    network: NetworkStats | None = None
    terminals: tuple = ()
    g_min: float = 0.1

    @property
    def length(self) -> float:
        """Box length L along the stretch axis, in R."""
        return float(self.box_hi[0] - self.box_lo[0])

    @property
    def n_droplets(self) -> int:
        return int(len(self.radii))

    def reduced_box(self, symmetry: str = "auto") -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """(mirror planes used, lo, hi) of the meshed box: the box cut at y = 0 and/or z = 0
        for each of :attr:`mirror` when ``symmetry`` is "auto"."""
        mirror = tuple(self.mirror) if symmetry == "auto" else ()
        lo = np.array(self.box_lo, dtype=float)
        hi = np.array(self.box_hi, dtype=float)
        for axis, name in ((1, "y"), (2, "z")):
            if name in mirror:
                lo[axis] = 0.0
        return mirror, lo, hi

"""Typed description of one scene: geometry family, material, loading, mesh, solver, outputs.

Conventions:

* Lengths inside a geometry are in units of the droplet radius R; R itself is in metres
  (``radius``). The stretch axis is x; the end faces x = 0 and x = L are grips and electrodes.
* Angles are in degrees, measured from the stretch axis x.
* Link spacing is ℓ = k·R; linked droplets overlap only for k < 2 (neck radius a = R√(1 − k²/4)).

Every model is frozen and forbids unknown keys, so a typo fails when the spec is read, with the
field's path in the message.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_serializer, \
    model_validator


class Strict(BaseModel):
    """Base of every spec model: frozen, unknown keys rejected."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def _touching(k: float, name: str = "k") -> float:
    if not 0.0 < k < 2.0:
        raise ValueError(
            f"{name} = {k}: linked droplets must overlap, 0 < {name} < 2 "
            f"(spacing ℓ = {name}·R; at {name} ≥ 2 neighbours do not touch)")
    return k


Spacing = Annotated[float, Field(description="link spacing ℓ/R; 0 < k < 2 (overlapping droplets)")]
AngleDeg = Annotated[float, Field(description="angle from the stretch axis x, degrees")]


class _Geometry(Strict):
    radius: float = Field(1e-3, gt=0, description="droplet radius R, m")
    margin: float = Field(3.0, ge=0.5, le=50,
                          description="elastomer margin around the droplets on the lateral faces, in R")
    a_min: float = Field(0.3, ge=0, lt=1,
                         description="smallest allowed neck radius between droplets that are not "
                                     "linked by the family (near-tangent rule), in R (default "
                                     "0.3: the thinnest neck of the linear family at k = 1.9 is "
                                     "0.312 R)")
    g_min: float = Field(0.1, ge=0, lt=1,
                         description="smallest allowed gap between droplets that are not linked "
                                     "by the family (near-tangent rule), in R")


class CylinderGeometry(_Geometry):
    """One straight LM cylinder of radius r along x through the whole box (the Pouillet reference)."""

    family: Literal["cylinder"] = "cylinder"
    r: float = Field(0.5, gt=0, le=5, description="cylinder radius r/R")
    length: float = Field(6.0, gt=0, le=1000, description="box length L/R")


class _PathGeometry(_Geometry):
    """A family whose droplet path runs from a first to a last droplet (every deterministic
    family but the cylinder and custom scenes): the electrodes can be the end faces or those two
    droplets."""

    electrodes: Literal["faces", "end_droplets"] = Field(
        "faces", description="'faces': the end faces x = 0 and x = L are the electrodes, and "
                             "every droplet they cut is at the electrode's potential. "
                             "'end_droplets': terminals touch only the first and the last "
                             "droplet of the path (the half of each that faces away from its "
                             "neighbours); the box is lengthened by `margin` beyond the "
                             "droplets, so no droplet reaches a grip")

    #: Options left out of the canonical JSON at these defaults, so that the id of every run
    #: that does not use them is what it was before they existed.
    omitted_defaults: ClassVar[dict] = {"electrodes": "faces"}

    @model_serializer(mode="wrap")
    def _omit_defaults(self, handler):
        d = handler(self)
        if isinstance(d, dict):
            for key, default in self.omitted_defaults.items():
                if d.get(key) == default:
                    d.pop(key)
        return d


class LinearGeometry(_PathGeometry):
    """Straight chain: centres (i·ℓ, 0, 0), i = 0…n; the end droplets are cut by the end faces."""

    family: Literal["linear"] = "linear"
    k: Spacing = 1.7
    n: int = Field(4, ge=1, le=10000, description="number of links")

    _k = field_validator("k")(classmethod(lambda cls, v: _touching(v)))


class SawtoothGeometry(_PathGeometry):
    """Zig-zag: centres (i·ℓcosθ, (i mod 2)·ℓ sinθ, 0), i = 0…n. Family γ = cot θ."""

    family: Literal["sawtooth"] = "sawtooth"
    k: Spacing = 1.7
    theta: AngleDeg = Field(40.0, gt=0, lt=90)
    n: int = Field(4, ge=1, le=10000, description="number of links")

    _k = field_validator("k")(classmethod(lambda cls, v: _touching(v)))


class HorseshoeGeometry(_PathGeometry):
    """Meander of half-periods (ℓ₂, θ₂), (ℓ₁, 180° − θ₁), (ℓ₂, 0°), (ℓ₂, −θ₂), alternate halves
    mirrored in y. Family γ = (−ℓ₁cosθ₁ + 2ℓ₂cosθ₂ + ℓ₂)/(ℓ₁sinθ₁ + ℓ₂sinθ₂)."""

    family: Literal["horseshoe"] = "horseshoe"
    k1: Spacing = 1.7
    k2: Spacing = 1.7
    theta1: AngleDeg = Field(90.0, ge=0, le=180)
    theta2: AngleDeg = Field(80.0, ge=0, lt=90)
    periods: int = Field(1, ge=1, le=1000, description="number of full periods (two half-periods)")
    link_order: str = Field(
        "ABCD", description="order of the four links within a half-period: a permutation of "
                            "A = (ℓ₂, θ₂), B = (ℓ₁, 180° − θ₁), C = (ℓ₂, 0°), D = (ℓ₂, −θ₂); "
                            "every order has the same family γ")
    halves: Literal["mirrored", "repeated"] = Field(
        "mirrored", description="'mirrored': every second half-period is the mirror image of "
                                "the first in y, so the path meanders about a line; "
                                "'repeated': every half-period is the same, so the path climbs "
                                "by ℓ₁sinθ₁ per half-period (a staircase)")

    @field_validator("link_order")
    @classmethod
    def _permutation(cls, v):
        if sorted(v) != list("ABCD"):
            raise ValueError(f"link_order = {v!r}: must be a permutation of the letters A, B, "
                             "C, D (each link of the half-period once)")
        return v

    omitted_defaults: ClassVar[dict] = {**_PathGeometry.omitted_defaults,
                                        "link_order": "ABCD", "halves": "mirrored"}

    _k1 = field_validator("k1")(classmethod(lambda cls, v: _touching(v, "k1")))
    _k2 = field_validator("k2")(classmethod(lambda cls, v: _touching(v, "k2")))


class RectangularGeometry(_PathGeometry):
    """Square wave: m links along +y, p along +x, m along −y, p along +x, per period. γ = p/m."""

    family: Literal["rectangular"] = "rectangular"
    k: Spacing = 1.7
    m: int = Field(2, ge=1, le=1000, description="links per vertical leg")
    p: int = Field(2, ge=1, le=1000, description="links per horizontal leg")
    periods: int = Field(1, ge=1, le=1000)

    _k = field_validator("k")(classmethod(lambda cls, v: _touching(v)))


class _Branched(_PathGeometry):
    k: Spacing = 1.7
    theta: AngleDeg = Field(45.0, gt=0, lt=90)
    n: int = Field(2, ge=1, le=10000, description="number of junction-to-junction cells")

    _k = field_validator("k")(classmethod(lambda cls, v: _touching(v)))


class DiamondGeometry(_Branched):
    """Junctions (2j·ℓcosθ, 0, 0) joined through two branch droplets at ±ℓ sinθ in y. γ = cot θ."""

    family: Literal["diamond"] = "diamond"


class TetrahedralGeometry(_Branched):
    """As diamond with three branch droplets at 120° around the x axis. γ = cot θ."""

    family: Literal["tetrahedral"] = "tetrahedral"


class PentahedralGeometry(_Branched):
    """As diamond with four branch droplets at 90° around the x axis. γ = cot θ."""

    family: Literal["pentahedral"] = "pentahedral"


class CustomGeometry(_Geometry):
    """Explicit droplet centres (and optional radii) in units of R. The box spans the centres'
    x range (the outermost droplets are cut by the end faces) unless ``length`` is given."""

    family: Literal["custom"] = "custom"
    centres: list[tuple[float, float, float]] = Field(
        ..., min_length=1, description="droplet centres (x, y, z), in R")
    radii: list[float] | None = Field(None, description="droplet radii in R (default all 1)")
    length: float | None = Field(None, gt=0, description="box length L/R (default: x range of centres)")

    @model_validator(mode="after")
    def _radii_match(self):
        if self.radii is not None:
            if len(self.radii) != len(self.centres):
                raise ValueError(f"radii has {len(self.radii)} entries but centres has "
                                 f"{len(self.centres)}")
            if any(not (r > 0 and math.isfinite(r)) for r in self.radii):
                raise ValueError("radii must all be positive and finite")
        for c in self.centres:
            if not all(math.isfinite(v) for v in c):
                raise ValueError(f"centre {c} is not finite")
        return self


#: smallest spacing of a pair scene: below it the two droplets nearly coincide and the link has
#: no length to measure (the random clusters have k ≥ 0.26)
PAIR_K_MIN = 0.2


class PairGeometry(_Geometry):
    """Two linked droplets at angle θ in a box, with terminals at their mid-planes: one link of
    the network model (lmee_hpc.geometry.pair); its Ω is that link's resistance."""

    family: Literal["pair"] = "pair"
    k: Spacing = 1.7
    theta: AngleDeg = Field(0.0, ge=0, le=90)
    ratio: float = Field(1.0, ge=0.3, le=1.0, description="radius of droplet 1 / radius of "
                                                          "droplet 0 (R)")
    gap: float = Field(3.0, ge=0.5, le=50, description="elastomer between the liquid metal "
                                                       "and each grip along x, in R")

    @field_validator("k")
    @classmethod
    def _k(cls, v):
        if not PAIR_K_MIN <= v < 2.0:
            raise ValueError(f"k = {v}: the pair scene needs {PAIR_K_MIN} ≤ k < 2")
        return v

    @model_validator(mode="after")
    def _neck_between_terminals(self):
        # The terminals are the half-droplets behind droplet 0's and beyond droplet 1's
        # mid-plane. Their half-spaces are disjoint for any d > 0, and for q = 1 all of the
        # union between the planes is the link. For q < 1 the neck circle, at distance
        # (d² + 1 − q²)/(2d) from centre 0, must lie before droplet 1's mid-plane: d² > 1 − q².
        q = self.ratio
        d = self.k * 0.5 * (1.0 + q)
        if d * d <= 1.0 - q * q + 1e-9:
            raise ValueError(f"k = {self.k}, ratio = {q}: the neck circle of the pair lies at or "
                             "beyond the smaller droplet's mid-plane (its terminal); the pair "
                             f"needs a centre distance k·(1 + q)/2 > √(1 − q²), i.e. "
                             f"k > {2.0 * math.sqrt(1.0 - q * q) / (1.0 + q):.4g}")
        return self


class ContactGeometry(_Geometry):
    """One droplet cut by the electrode face x = 0, centre at x = h, with a terminal at its
    mid-plane x = h: one electrode contact of the network model (lmee_hpc.geometry.pair)."""

    family: Literal["contact"] = "contact"
    h: float = Field(0.5, ge=0.1, lt=0.95, description="distance of the droplet centre from "
                                                       "the face x = 0, in R (at h = 0 the "
                                                       "terminal would touch the face)")
    gap: float = Field(3.0, ge=0.5, le=50, description="elastomer between the droplet and the "
                                                       "grip x = L, in R")


#: Deterministic families. The job layer extends this union (random clusters).
DETERMINISTIC_GEOMETRIES = (CylinderGeometry, LinearGeometry, SawtoothGeometry, HorseshoeGeometry,
                            RectangularGeometry, DiamondGeometry, TetrahedralGeometry,
                            PentahedralGeometry, CustomGeometry, PairGeometry, ContactGeometry)

from .random import RandomGeometry  # noqa: E402  (subclasses _Geometry above)

Geometry = Annotated[
    Union[CylinderGeometry, LinearGeometry, SawtoothGeometry, HorseshoeGeometry,
          RectangularGeometry, DiamondGeometry, TetrahedralGeometry, PentahedralGeometry,
          CustomGeometry, PairGeometry, ContactGeometry, RandomGeometry],
    Field(discriminator="family"),
]


class Material(Strict):
    lm_model: Literal["fluid_cavity", "soft_solid"] = Field(
        "fluid_cavity", description="liquid metal as a hydrostatic fluid cavity (one pressure per "
                                    "cluster, exact volume) or as a soft incompressible solid")
    mu: float = Field(1.0e5, gt=0, le=1e12, description="elastomer shear modulus μ, Pa")
    lm_ratio: float = Field(1e-4, gt=0, le=1e-1,
                            description="liquid-metal shear modulus as a fraction of μ (soft_solid "
                                        "model only; results converge as → 0)")
    sigma: float = Field(3.4e6, gt=0, description="liquid-metal conductivity σ, S/m (EGaIn 3.4e6)")
    surface_tension: float = Field(
        0.0, ge=0, description="tension γ_s of the liquid-metal–elastomer interface, N/m (0: "
                               "none; EGaIn ≈ 0.6, oxide skin aside). Adds the interface energy "
                               "γ_s·(deformed interface area) to the mechanics, in both LM "
                               "models; what counts is γ_s/(μR), recorded with each run")

    capillary_reference: Literal["preloaded", "relaxed"] = Field(
        "preloaded", description="state at λ = 1 under surface tension: 'preloaded' keeps the "
                                 "cured shape, stress-free, each cluster at the Laplace pressure "
                                 "2γ_s/R of its droplets, the necks held by a dead pre-load "
                                 "(stable only while γ_s/(μR) is small against the neck rims' "
                                 "curvature); 'relaxed' lets the necks reshape under surface "
                                 "tension against the elastomer first (needs surface_tension)")

    @field_validator("surface_tension")
    @classmethod
    def _finite_tension(cls, v):
        if not math.isfinite(v):
            raise ValueError("surface_tension must be finite")
        return v

    @model_serializer(mode="wrap")
    def _omit_no_tension(self, handler):
        # Left out at their defaults (no surface tension), so the canonical JSON and the id of
        # every run without it is what it was before these options existed.
        d = handler(self)
        if isinstance(d, dict):
            if d.get("surface_tension") == 0.0:
                d.pop("surface_tension")
            if d.get("capillary_reference") == "preloaded":
                d.pop("capillary_reference")
        return d


class Loading(Strict):
    lambda_max: float = Field(2.0, gt=0, le=10, description="final stretch λ_max (1 = unloaded)")
    steps: int = Field(10, ge=1, le=10000, description="load steps from λ = 1 to λ_max (the "
                                                       "reported curve points)")
    min_increment: float = Field(1e-4, gt=0, description="smallest Δλ adaptive cut-back may reach "
                                                          "before the run fails NEWTON_DIVERGED")
    max_cutbacks: int = Field(12, ge=0, le=50, description="Δλ halvings allowed within one step")
    mode: Literal["uniaxial", "plane_strain"] = Field(
        "uniaxial", description="'uniaxial': the lateral faces are traction-free, so a "
                                "homogeneous sample contracts by λ^(-1/2) in y and z. "
                                "'plane_strain': the faces z = const are held (u_z = 0), as in "
                                "a two-dimensional model of a planar pattern or a thin layer "
                                "bonded to a stiff one, so it contracts by 1/λ in y alone")

    @field_validator("lambda_max")
    @classmethod
    def _finite(cls, v):
        if not math.isfinite(v):
            raise ValueError("lambda_max must be finite")
        return v

    @model_serializer(mode="wrap")
    def _omit_default_mode(self, handler):
        # Left out at its default, so that the canonical JSON and the id of every run that
        # does not ask for plane strain are what they were before the option existed.
        d = handler(self)
        if isinstance(d, dict) and d.get("mode") == "uniaxial":
            d.pop("mode")
        return d


#: Largest element size on a rim, in units of its ρ, of meshes that are refined (mesh.refine ≥ 1,
#: nested studies). Measured at h = 0.6 R, ρ = 0.15 R: with the neck size alone (0.29 R ≈ 2ρ)
#: 36 of 121 new rim nodes of the linear chain's second refinement could only move part of the
#: way onto the rim (a gap of 0.013 R left); with ≤ 1.5ρ the chain's all reach it, but 45 of 122
#: on the oblique necks of the three-droplet custom scene do not; with ≤ 1.0ρ every rim node of
#: both does, at 2.4× the nodes of the chain's second refinement.
NESTED_RIM_SIZE = 1.0


class MeshOptions(Strict):
    h: float = Field(0.3, gt=0, le=5, description="element size at liquid-metal surfaces, in R")
    h_far: float = Field(1.0, gt=0, le=20, description="element size far from the droplets, in R")
    neck_refinement: float = Field(0.5, gt=0, le=1,
                                   description="element size at necks as a fraction of h (also "
                                               "capped at half the neck radius)")
    neck_fillet: float = Field(
        0.15, ge=0, le=0.5,
        description="radius ρ of the rim that rounds every neck, in R (default 0.15; 0 keeps the "
                    "sharp re-entrant edge of the union of spheres, whose answer depends on the "
                    "cells at the edge and on which paths lose stability at large stretch). A "
                    "neck whose rim of this radius cannot exist (it would bridge a gap or crowd "
                    "another rim) gets a smaller one; the result lists every neck's ρ")
    symmetry: Literal["auto", "none"] = Field(
        "auto", description="'auto': mesh only the irreducible part of mirror-symmetric scenes")
    order: int = Field(1, ge=1, le=2, description="geometric order of the mesh (1: straight "
                                                  "tets; 2: curved cells, their edge nodes on "
                                                  "the droplet, rim and box surfaces)")
    refine: int = Field(0, ge=0, le=4,
                        description="uniform refinements of the gmsh mesh made with h, h_far: "
                                    "each splits every tetrahedron into 8 and puts the new "
                                    "boundary nodes on the CAD surfaces, so the element sizes "
                                    "are h/2^refine, h_far/2^refine (nested levels of one mesh)")
    rim_size: float | None = Field(
        None, gt=0, le=10,
        description="largest element size on a rounded neck's rim before refinement, as a "
                    "multiple of that rim's ρ (default: none, unless mesh.refine ≥ 1, then "
                    "1.0). A rim coarser than its ρ cannot take its refined nodes: moving them "
                    "onto the rim would fold cells, so its geometry would not converge with the "
                    "levels. Nested studies set it on every level")
    feature_size: float | None = Field(
        None, gt=0, le=1,
        description="element size at sub-cell CAD features, as a fraction of h (default: none). "
                    "Where rims meet a third droplet, the booleans leave faces and edges far "
                    "smaller than h; meshed at h they become sliver cells, which slow the "
                    "iterative mechanics solver's multigrid. With this set, every liquid-metal "
                    "edge shorter than h/2 and face smaller than (h/2)² gets cells of this "
                    "fraction of h, graded back to h within 2 h")

    @property
    def h_effective(self) -> float:
        """Element size at the liquid-metal surfaces after the refinements, in R."""
        return self.h / 2 ** self.refine

    @property
    def rim_cap(self) -> float | None:
        """The rim size cap the mesher applies (multiple of ρ), or None for none."""
        if self.rim_size is not None:
            return self.rim_size
        return NESTED_RIM_SIZE if self.refine >= 1 else None

    @model_serializer(mode="wrap")
    def _omit_no_refinement(self, handler):
        # Left out at their defaults (no refinement, no rim cap, no feature cells), so the
        # canonical JSON and the id of every run without them is what it was before the options
        # existed.
        d = handler(self)
        if isinstance(d, dict):
            if d.get("refine") == 0:
                d.pop("refine")
            for name in ("rim_size", "feature_size"):
                if d.get(name) is None:
                    d.pop(name, None)
        return d


class SolverOptions(Strict):
    mechanics: Literal["auto", "direct", "iterative"] = Field(
        "auto", description="linear solver of each Newton step: MUMPS LU, or Krylov with a block "
                            "preconditioner; 'auto' is MUMPS while its planned memory fits half of "
                            "the memory available to each rank")
    newton_rtol: float = Field(1e-9, gt=0, lt=1, description="Newton relative residual tolerance")
    newton_atol: float = Field(1e-11, gt=0, lt=1,
                               description="Newton absolute residual tolerance, dimensionless "
                                           "(scaled by μR²)")
    newton_max_it: int = Field(25, ge=1, le=200)
    electrostatics: Literal["auto", "direct", "iterative"] = Field(
        "auto", description="linear solver of the potential: MUMPS Cholesky ('direct') or CG + "
                            "BoomerAMG ('iterative'); 'auto' is direct up to 200,000 potential "
                            "dofs")
    electro_rtol: float = Field(1e-10, gt=0, lt=1, description="CG relative tolerance "
                                                               "(iterative electrostatics)")
    electro_degree: int = Field(2, ge=1, le=3, description="Lagrange degree of the potential")
    lm_remesh: bool = Field(
        True, description="where the liquid-metal mesh cannot follow its boundary at a large "
                          "stretch (the mechanics converged), solve the electrostatics of that "
                          "and later steps on a fresh mesh of the deformed liquid metal instead "
                          "of failing ELEMENT_INVERTED (end-face electrodes, no fields or "
                          "resistance bounds requested; the record's checks.lm_remesh says "
                          "where and by how much the two discretisations differ)")
    quadrature_degree: int = Field(4, ge=1, le=12, description="quadrature degree of the "
                                                               "hyperelastic forms")
    timeout_s: float | None = Field(14400.0, gt=0, description="wall-time budget of one run, s "
                                    "(the run fails TIMEOUT rather than hang; null: no limit)")
    model: Literal["fem", "network"] = Field(
        "fem", description="'fem': finite elements (mechanics + electrostatics); 'network': "
                           "droplets as nodes and necks as resistors with a link law, centres "
                           "carried affinely by the stretch, Kirchhoff's laws at every load step "
                           "(lmee_hpc.network; the mesh and mechanics options are not used)")
    link_law: str = Field(
        "affine", pattern=r"^(affine|law-[0-9a-f]{16})$",
        description="link law of the network model: 'affine' (thin wires carried by the "
                    "stretch) or the id of a law fitted by `lmee network fit`")

    @model_serializer(mode="wrap")
    def _omit_fem_defaults(self, handler):
        # Left out at their defaults, so the canonical JSON and the id of every finite-element
        # run is what it was before the network model, the electrostatics choice and the
        # remeshing fallback existed.
        d = handler(self)
        if isinstance(d, dict):
            if d.get("model") == "fem":
                d.pop("model")
            if d.get("link_law") == "affine":
                d.pop("link_law")
            if d.get("electrostatics") == "auto":
                d.pop("electrostatics")
            if d.get("lm_remesh") is True:
                d.pop("lm_remesh")
        return d


class Outputs(Strict):
    fields: bool = Field(False, description="store the fields of the liquid metal and the "
                                            "elastomer (displacement, pressure, potential, "
                                            "current density, det F) at λ = 1 and every "
                                            "reported step, in the run's HDF5 file with XDMF "
                                            "files for ParaView beside it")
    curves: bool = Field(True, description="store the resistance/stress curve per step")
    error_estimate: Literal["none", "two_level"] = Field(
        "none", description="'two_level': also solve the scene on a mesh with h × 2 (h_far kept) "
                            "and store |f_h − f∞| of ΔΩ/Ω0 at λ_max (Ω0 when λ_max = 1) from a "
                            "two-level Richardson estimate with assumed order 2; costs one "
                            "coarser solve. Ignored inside a convergence study (the study gives "
                            "every level its Richardson estimate). 'none': no estimate")

    resistance_bounds: bool = Field(
        False, description="also solve the dual (Raviart–Thomas flux) problem at every step: "
                           "a guaranteed upper bound Ω_up beside the primal Ω_h ≤ Ω, for the "
                           "electrostatic error of the meshed, deformed liquid metal (not the "
                           "geometry or mechanics error); costs one saddle-point solve per step")

    @model_serializer(mode="wrap")
    def _omit_default_estimate(self, handler):
        # Left out at their defaults, so the canonical JSON, and with it the id of every run
        # and job that does not ask for them, is what it was before these options existed.
        d = handler(self)
        if isinstance(d, dict):
            if d.get("error_estimate") == "none":
                d.pop("error_estimate")
            if d.get("resistance_bounds") is False:
                d.pop("resistance_bounds")
        return d


class SceneSpec(Strict):
    """Everything one run needs. ``geometry.family`` selects the droplet family."""

    geometry: Geometry
    material: Material = Material()
    loading: Loading = Loading()
    mesh: MeshOptions = MeshOptions()
    solver: SolverOptions = SolverOptions()
    outputs: Outputs = Outputs()

    @model_validator(mode="after")
    def _model_fits_scene(self):
        net = self.solver.model == "network"
        if getattr(self.geometry, "placement", "sequential") == "boolean" and not net:
            raise ValueError("geometry.placement: 'boolean' has no near-tangent rule and cannot "
                             "be meshed; use it with solver.model: network")
        if net and self.geometry.family == "cylinder":
            raise ValueError("solver.model: the network model needs droplets; the cylinder "
                             "family has none (its answer is Pouillet's λ² − 1)")
        if net and self.outputs.error_estimate != "none":
            raise ValueError("outputs.error_estimate: a mesh estimate; the network model "
                             "carries its own (error_method), drop this option")
        if net and self.loading.mode != "uniaxial":
            raise ValueError("loading.mode: the network model's links follow a uniaxial "
                             "stretch; plane strain needs the finite elements (solver.model: "
                             "fem)")
        if self.solver.link_law != "affine" and not net:
            raise ValueError("solver.link_law: only used by solver.model: network")
        terminals = (self.geometry.family in ("pair", "contact")  # electrodes inside droplets
                     or getattr(self.geometry, "electrodes", "faces") == "end_droplets")
        if net and getattr(self.geometry, "electrodes", "faces") != "faces":
            raise ValueError("geometry.electrodes: the network model's electrodes are the end "
                             "faces; terminals in the end droplets need solver.model: fem")
        if self.outputs.resistance_bounds and (net or terminals):
            raise ValueError("outputs.resistance_bounds: the dual bound needs the end faces as "
                             "electrodes and a mesh; the network model, the pair and contact "
                             "families and electrodes: end_droplets (terminals inside "
                             "droplets) have no such bound")
        return self

    @model_validator(mode="after")
    def _reference_needs_tension(self):
        mat = self.material
        if mat.capillary_reference != "preloaded" and mat.surface_tension == 0.0:
            raise ValueError("material.capillary_reference: 'relaxed' only means something "
                             "with a surface_tension > 0 (without one the reference is the "
                             "cured shape)")
        if mat.surface_tension > 0.0 and self.solver.model == "network":
            raise ValueError("material.surface_tension: the network model's link laws are "
                             "calibrated without surface tension; use solver.model: fem")
        return self

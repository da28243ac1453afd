"""Spec of the random-cluster family (placement process, radii law, near-tangent rule).

Droplets are placed in the *composite region* D = [0, Lx] × [−Ly/2, Ly/2] × [−Lz/2, Lz/2]
(lengths in units of the reference radius R = ``radius``); the mechanics box adds ``margin`` of
elastomer on each lateral side. The end faces x = 0 and x = Lx cut the droplets that cross them;
laterally every droplet lies inside D. The placement process, the near-tangent rule and the
network analysis are described in :mod:`lmee_hpc.geometry.random`.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, model_serializer, model_validator

from .scene import Strict, _Geometry

__all__ = ["ListRadii", "LognormalRadii", "MonodisperseRadii", "RadiusLaw", "RandomGeometry"]


class MonodisperseRadii(Strict):
    """Every droplet has radius R (1 in units of R)."""

    law: Literal["monodisperse"] = "monodisperse"


class LognormalRadii(Strict):
    """Lognormal radii with the given mean and coefficient of variation, truncated to
    [min_radius, max_radius] (drawn by inverse transform on the truncated range)."""

    law: Literal["lognormal"] = "lognormal"
    mean: float = Field(1.0, gt=0, le=10, description="mean droplet radius, in R")
    cv: float = Field(0.2, gt=0, le=2, description="coefficient of variation (std / mean)")
    min_radius: float = Field(0.3, gt=0, description="smallest radius drawn, in R")
    max_radius: float = Field(3.0, gt=0, description="largest radius drawn, in R")

    @model_validator(mode="after")
    def _range(self):
        if not self.min_radius < self.mean < self.max_radius:
            raise ValueError(f"need min_radius < mean < max_radius, got {self.min_radius}, "
                             f"{self.mean}, {self.max_radius}")
        return self


class ListRadii(Strict):
    """Explicit radii, used in order and cycled: droplet i has radius values[i mod len]."""

    law: Literal["list"] = "list"
    values: list[Annotated[float, Field(gt=0, le=10)]] = Field(
        ..., min_length=1, description="droplet radii, in R")


RadiusLaw = Annotated[Union[MonodisperseRadii, LognormalRadii, ListRadii],
                      Field(discriminator="law")]


class RandomGeometry(_Geometry):
    """Random droplet cluster at volume fraction φ, reproducible from its seed."""

    family: Literal["random"] = "random"
    Lx: float = Field(10.0, gt=0, le=500, description="length of the composite region along the "
                                                       "stretch axis (= box length L), in R")
    Ly: float = Field(10.0, gt=0, le=500, description="width of the composite region in y, in R")
    Lz: float = Field(10.0, gt=0, le=500, description="width of the composite region in z, in R")
    phi: float = Field(0.3, gt=0, lt=0.7, description="target LM volume fraction of the "
                                                       "composite region")
    radii: RadiusLaw = Field(default_factory=MonodisperseRadii,
                             description="droplet radius law")
    process: Literal["penetrable", "cherry_pit"] = Field(
        "penetrable", description="'penetrable': droplets may overlap freely (down to the "
                                  "degeneracy limit, centres ≥ 0.25·min(rᵢ, rⱼ) apart); "
                                  "'cherry_pit': each droplet has a hard core of radius "
                                  "hard_core·r that no other core may enter")
    hard_core: float = Field(0.5, gt=0, lt=1,
                             description="hard-core radius as a fraction of the droplet radius "
                                         "(cherry_pit only): centres ≥ hard_core·(rᵢ + rⱼ) apart")
    seed: int = Field(0, ge=0, description="seed of the PCG64 generator")
    mechanics_droplets: Literal["backbone", "all"] = Field(
        "backbone", description="droplets put in the scene: the current-carrying backbone "
                                "(as the paper did) or all placed droplets")
    max_droplets: int = Field(20000, ge=1, le=10_000_000,
                              description="placement stops with an error beyond this count")
    placement: Literal["sequential", "boolean"] = Field(
        "sequential", description="'sequential': seeded random sequential addition with the "
                                  "near-tangent rule (meshable); 'boolean': the Boolean model of "
                                  "penetrable spheres, no near-tangent rule, fast at 10⁶ "
                                  "droplets (network model only; process and hard_core, a_min, "
                                  "g_min are not used)")

    @model_serializer(mode="wrap")
    def _omit_sequential(self, handler):
        # Left out at its default, so the id of every existing random run is unchanged.
        d = handler(self)
        if isinstance(d, dict) and d.get("placement") == "sequential":
            d.pop("placement")
        return d

    @model_validator(mode="after")
    def _boolean_process(self):
        if self.placement == "boolean" and self.process != "penetrable":
            raise ValueError("placement: 'boolean' is the penetrable process; drop "
                             "process: cherry_pit")
        return self

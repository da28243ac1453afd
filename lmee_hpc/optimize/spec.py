"""Optimisation specs: a scene template, free parameters with bounds, an objective, a budget.

An optimisation file (YAML or JSON) carries the scene sections of a job file (``geometry``,
``material``, ``loading``, ``mesh``, ``solver``, ``outputs``; the values of the parameters that
are not free) plus:

* ``name``: the label of the optimisation; its candidates are the runs of one job of that name;
* ``free``: the free parameters, ``{key: {low, high}}``, keys as in a sweep (``theta``, ``k1``,
  ``material.mu``); integer fields take integer bounds;
* ``objective``: ``gauge_factor`` (G = target), ``dR`` (ΔΩ/Ω0 at a load-step stretch λ =
  target) or ``min_abs_gauge_factor`` (|G| as small as possible), each with a ``tolerance``;
* ``constraints``: which candidate geometries count as valid (checked by the geometry code
  before anything is queued);
* ``budget``: evaluations (runs) and wall time;
* ``optimizer``: the sampler's seed, given start points (known designs), the size of the
  space-filling start, the batch size;
* ``screen`` (optional): a cheaper model (scene overrides) that screens candidates first; the
  best screened points start the optimisation on the spec's own scene.

The optimisation's identity (:meth:`OptimizeSpec.optimization_id`) is the hash of everything but
``description``, ``budget`` and ``optimizer.batch``, and of the result format: raising the
budget or changing the batch size continues the same optimisation; any other change, or a new
result format, starts a new one.
"""

from __future__ import annotations

import hashlib
import math
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, Field, ValidationError, model_validator

from ..errors import SpecInvalid
from ..spec.job import (_SCENE_SECTIONS, AnyGeometry, canonical_json, format_validation_error,
                        param_name, parse_text, resolve_parameter, _non_finite, _to_json_text)
from ..spec.scene import Loading, Material, MeshOptions, Outputs, SolverOptions, Strict


class FreeParameter(Strict):
    """A free parameter and its bounds (closed interval, in the field's own unit)."""

    low: float = Field(..., description="lower bound (in the parameter's unit: R, degrees, Pa…)")
    high: float = Field(..., description="upper bound (same unit); must exceed low")

    @model_validator(mode="after")
    def _ordered(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ValueError("bounds must be finite")
        if not self.high > self.low:
            raise ValueError(f"high ({self.high}) must exceed low ({self.low})")
        return self


class _Objective(Strict):
    tolerance: float = Field(0.05, gt=0, description="the target counts as reached when the "
                             "quantity is this close to it, error interval included (same "
                             "unit as the quantity: dimensionless)")


class GaugeFactorTarget(_Objective):
    """Minimise |G − target|, G = d(ΔΩ/Ω0)/dλ at λ = 1 (the result's ``gauge_factor``)."""

    kind: Literal["gauge_factor"] = "gauge_factor"
    target: float = Field(..., description="wanted gauge factor G (dimensionless)")


class DRTarget(_Objective):
    """Minimise |ΔΩ/Ω0(λ) − target| at one load-step stretch λ."""

    kind: Literal["dR"] = "dR"
    lam: float = Field(..., gt=1, description="stretch λ at which ΔΩ/Ω0 is read; must be one of "
                                              "the load steps 1 + i·(λ_max − 1)/steps")
    target: float = Field(..., description="wanted ΔΩ/Ω0 at lam (dimensionless)")


class MinAbsGaugeFactor(_Objective):
    """Minimise |G| (a strain-insensitive conductor): the G = 0 target."""

    kind: Literal["min_abs_gauge_factor"] = "min_abs_gauge_factor"

    @property
    def target(self) -> float:
        return 0.0


Objective = Annotated[Union[GaugeFactorTarget, DRTarget, MinAbsGaugeFactor],
                      Field(discriminator="kind")]


class Constraints(Strict):
    """Which candidate geometries are valid. A candidate that fails is reported to the
    optimiser as infeasible and never queued."""

    adjusted_pairs: Literal["forbid", "allow"] = Field(
        "forbid", description="'forbid': a candidate whose droplets the near-tangent rule had to "
                              "move (its path is then not the family's as parametrised) is "
                              "infeasible; 'allow': such candidates are run as adjusted")
    min_neck: float = Field(0.0, ge=0, lt=1, description="smallest neck radius allowed on the "
                            "conducting path, in R (0: any neck the geometry accepts)")


class Budget(Strict):
    """When to stop proposing (runs already queued are finished)."""

    evaluations: int = Field(30, ge=1, le=100000, description="candidate runs, at most")
    wall_time_s: float | None = Field(None, gt=0, description="wall time since the first "
                                      "candidate was queued, s (null: no limit)")


class OptimizerOptions(Strict):
    """Optuna's TPE sampler after a scrambled-Sobol start (docs/optimize.md says why)."""

    seed: int = Field(0, ge=0, le=2**31 - 1, description="seed of the start design and sampler")
    initial: int | None = Field(None, ge=1, le=1000, description="space-filling start "
                                "candidates (default 2·d + 1, d free parameters)")
    start_points: list[dict[str, float]] = Field(
        [], max_length=1000, description="candidates run before the space-filling start, each "
        "a value for every free parameter (known designs, e.g. a published case); with a "
        "screen they are screened first")
    batch: int = Field(1, ge=1, le=1000, description="candidates proposed at once, so that as "
                                                     "many workers are busy (CLI --batch)")
    significant_digits: int = Field(6, ge=2, le=15, description="candidate values are rounded "
                                    "to this many significant digits (readable parameters, "
                                    "stable run ids)")


class Screen(Strict):
    """A cheaper model that screens candidates first; the spec's own scene confirms the best.

    The screening stage is an optimisation of its own (name ``<name>.screen``, its own job) on
    the scene with ``overrides`` applied: a coarser mesh today (``mesh: {h: 0.8}``), a network
    model where the scene offers one (``solver: {model: network}``). When its ``evaluations``
    are used (or it reaches the target), the best ``confirm`` screened points start the main
    optimisation in place of the Sobol design, and the main stage goes on with its own budget.
    """

    overrides: dict[str, dict[str, Any]] = Field(
        ..., min_length=1, description="scene sections and the fields to change for screening, "
                                       "e.g. {mesh: {h: 0.8}} or {solver: {model: network}}")
    evaluations: int = Field(40, ge=1, le=100000, description="screening runs, at most")
    confirm: int = Field(3, ge=1, le=1000, description="best screened points run with the "
                                                       "spec's own scene first")

    @model_validator(mode="after")
    def _sections(self):
        for k in self.overrides:
            if k not in _SCENE_SECTIONS:
                raise ValueError(f"overrides.{k}: not a scene section (one of "
                                 f"{', '.join(_SCENE_SECTIONS)})")
        return self


class OptimizeSpec(Strict):
    """An optimisation: scene template, free parameters, objective, constraints, budget."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$",
                      description="label of the optimisation (and of its job)")
    description: str = Field("", max_length=2000, description="free text")
    geometry: AnyGeometry
    material: Material = Material()
    loading: Loading = Loading()
    mesh: MeshOptions = MeshOptions()
    solver: SolverOptions = SolverOptions()
    outputs: Outputs = Outputs()
    free: dict[str, FreeParameter] = Field(..., min_length=1,
                                           description="free parameters and their bounds")
    objective: Objective
    constraints: Constraints = Constraints()
    budget: Budget = Budget()
    optimizer: OptimizerOptions = OptimizerOptions()
    screen: Screen | None = Field(None, description="optional cheaper screening stage")
    max_attempts: int = Field(3, ge=1, le=100, description="starts of a candidate run before a "
                                                           "lost lease makes it FAILED")

    @model_validator(mode="after")
    def _check(self):
        gcls = type(self.geometry)
        seen: dict[tuple[str, str], str] = {}
        for key, bounds in self.free.items():
            path = resolve_parameter(gcls, key, f"free.{key}")
            if path in seen:
                raise ValueError(f"free.{key}: same parameter as '{seen[path]}'")
            seen[path] = key
            kind = _field_kind(gcls, path)
            if kind is None:
                raise ValueError(f"free.{key}: not a number field (only int and float fields "
                                 f"can be free)")
            if kind is int and not (bounds.low.is_integer() and bounds.high.is_integer()):
                raise ValueError(f"free.{key}: an integer field takes integer bounds")
        for i, point in enumerate(self.optimizer.start_points):
            where = f"optimizer.start_points[{i}]"
            missing = [k for k in self.free if k not in point]
            extra = [k for k in point if k not in self.free]
            if missing or extra:
                raise ValueError(f"{where}: give a value for each free parameter and nothing "
                                 f"else (missing: {', '.join(missing) or '-'}; not free: "
                                 f"{', '.join(extra) or '-'})")
            for k, v in point.items():
                b = self.free[k]
                if not (math.isfinite(v) and b.low <= v <= b.high):
                    raise ValueError(f"{where}.{k} = {v}: outside the bounds "
                                     f"[{b.low:g}, {b.high:g}] of free.{k}")
        if ("mesh", "h") in seen:
            raise ValueError("free.mesh.h: the mesh is not a design parameter (it sets the "
                             "accuracy of every candidate)")
        if isinstance(self.objective, DRTarget):
            ld = self.loading
            steps = [1 + i * (ld.lambda_max - 1) / ld.steps for i in range(1, ld.steps + 1)]
            if not any(abs(s - self.objective.lam) <= 1e-9 * s for s in steps):
                raise ValueError(f"objective.lam = {self.objective.lam}: not a load step "
                                 f"(steps are at λ = {', '.join(f'{s:g}' for s in steps)})")
        elif self.loading.lambda_max <= 1:
            raise ValueError("objective: G needs a load step (loading.lambda_max > 1)")
        return self

    # ---------------------------------------------------------------------------------------

    def screening_spec(self) -> "OptimizeSpec":
        """The screening stage as an optimisation of its own (``screen`` must be set).

        Raises:
            SpecInvalid: the overrides make an invalid scene (naming ``screen.overrides``).
        """
        doc = self.model_dump(mode="json")
        for section, fields in self.screen.overrides.items():
            doc[section] = {**doc[section], **fields}
        doc.pop("screen")
        doc["name"] = (self.name[:92] + ".screen")
        doc["budget"] = {"evaluations": self.screen.evaluations,
                         "wall_time_s": self.budget.wall_time_s}
        try:
            return optimize_from_data(doc, "screen")
        except SpecInvalid as exc:
            raise SpecInvalid("\n".join(f"screen.overrides: {line}"
                                         for line in exc.message.splitlines())) from None

    def paths(self) -> dict[str, tuple[str, str]]:
        """Free parameter key → (section, field)."""
        return {k: resolve_parameter(type(self.geometry), k, k) for k in self.free}

    def names(self) -> dict[str, str]:
        """Free parameter key → its name in a run's ``params`` (``theta``, ``material.mu``)."""
        return {k: param_name(p) for k, p in self.paths().items()}

    def is_int(self, key: str) -> bool:
        return _field_kind(type(self.geometry), self.paths()[key]) is int

    def n_initial(self) -> int:
        return self.optimizer.initial or 2 * len(self.free) + 1

    def scene_document(self) -> dict[str, Any]:
        """The scene sections as plain JSON (the template every candidate starts from)."""
        return {s: getattr(self, s).model_dump(mode="json") for s in _SCENE_SECTIONS}

    def optimization_id(self) -> str:
        """sha256 of the spec without description, budget and batch size, and of the result
        format: after a change of format (new physics or geometry, new run ids) the same spec
        is a new optimisation, not one that mixes results of both formats."""
        from .. import RESULT_FORMAT_VERSION

        doc = self.model_dump(mode="json")
        for k in ("description", "budget"):
            doc.pop(k, None)
        doc["optimizer"].pop("batch", None)
        if not doc["optimizer"].get("start_points"):  # the id it had before the option
            doc["optimizer"].pop("start_points", None)
        if doc.get("screen") is None:  # no screening stage: the id it had before the option
            doc.pop("screen", None)
        return hashlib.sha256((f"lmee-optimize:v{RESULT_FORMAT_VERSION}:" + canonical_json(doc))
                              .encode()).hexdigest()


def _field_kind(gcls: type[BaseModel], path: tuple[str, str]) -> type | None:
    from ..spec.scene import SceneSpec

    model = gcls if path[0] == "geometry" else SceneSpec.model_fields[path[0]].annotation
    ann = model.model_fields[path[1]].annotation
    args = [a for a in (typing.get_args(ann) or (ann,)) if a is not type(None)]
    if args == [int]:
        return int
    if args == [float]:
        return float
    return None


def optimize_from_data(data: Any, source: str = "<spec>") -> OptimizeSpec:
    """Validate a parsed optimisation document.

    Raises:
        SpecInvalid: one line per invalid field, with its path.
    """
    if not isinstance(data, dict):
        raise SpecInvalid(f"{source}: an optimisation spec is a mapping of keys (name, geometry, "
                          f"free, objective, ...), got {type(data).__name__}")
    bad = _non_finite(data)
    if bad:
        raise SpecInvalid(f"{bad}: must be a finite number")
    if isinstance(data.get("geometry"), dict) and "centres_file" in data["geometry"]:
        raise SpecInvalid("geometry.centres_file: not supported in an optimisation (give "
                          "centres inline)")
    try:
        spec = OptimizeSpec.model_validate_json(_to_json_text(data), strict=True)
    except ValidationError as exc:
        raise SpecInvalid(format_validation_error(exc)) from None
    if spec.screen is not None:
        spec.screening_spec()  # its scene must be valid too, at load time
    return spec


def load_optimize(path: str | Path) -> OptimizeSpec:
    """Read and validate an optimisation file (``.json`` is JSON, anything else YAML)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecInvalid(f"{path}: cannot read: {exc.strerror}") from None
    return optimize_from_data(parse_text(text, path.name), path.name)


def optimize_schema() -> dict[str, Any]:
    """JSON Schema of an optimisation file."""
    schema = OptimizeSpec.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://lmee-hpc.invalid/schemas/optimize.schema.json"
    return schema

"""Job specs: one family, a sweep over any parameter, seeds, mesh levels → many runs.

A job file (YAML or JSON) carries the fields of :class:`~lmee_hpc.spec.scene.SceneSpec` at top
level (``geometry``, ``material``, ``loading``, ``mesh``, ``solver``, ``outputs``) plus:

* ``name``: a short label (letters, digits, ``_.-``);
* ``sweep``: ``grid`` (cartesian product of lists) and/or ``zip`` (lists taken in step). Keys are
  bare family parameter names (``k``, ``theta``, ``k1``) or dotted paths (``material.mu``,
  ``loading.lambda_max``, ``geometry.k``, ``mesh.h``);
* ``seeds``: a list of seeds, or ``{start, count}``, for stochastic families (those whose geometry
  has a ``seed`` field); each seed is one run;
* ``convergence``: ``{levels, ratio, nested}``, runs the scene on ``levels`` meshes with
  ``mesh.h`` divided by ``ratio`` per level, or (``nested: true``) on the level-0 mesh refined
  once more per level (``mesh.refine``); the store writes each level's estimates when the last
  level is done, and ``outputs.error_estimate`` is dropped from the levels (the study wins);
* ``max_attempts``: how often a run may be started before a lost lease makes it FAILED;
* ``output_dir``: folder for this job's HDF5 array files, relative to the spec file's folder.

A custom geometry may name ``centres_file`` (CSV with columns x, y, z[, r] in R, or a JSON/YAML
list) instead of ``centres``; it is read relative to the spec file's folder at load time.

:func:`load_job` validates the file, and :meth:`JobSpec.expand` validates every run the sweep
makes; both raise :class:`~lmee_hpc.errors.SpecInvalid` with one line per problem,
``field.path: reason``.
"""

from __future__ import annotations

import csv
import hashlib
import importlib
import io
import itertools
import json
import logging
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Union

import yaml
from pydantic import BaseModel, Field, ValidationError, create_model, field_validator, \
    model_serializer, model_validator

from .. import RESULT_FORMAT_VERSION
from ..errors import SpecInvalid
from .scene import (NESTED_RIM_SIZE, Loading, Material, MeshOptions, Outputs, SceneSpec,
                    SolverOptions, Strict)

log = logging.getLogger(__name__)

#: Geometry fields every family shares; they appear in a run's ``params`` only when swept.
_COMMON_GEOMETRY_FIELDS = ("family", "radius", "margin", "a_min", "g_min")
_SCENE_SECTIONS = ("geometry", "material", "loading", "mesh", "solver", "outputs")
_MAX_REPORTED_ERRORS = 25


# --------------------------------------------------------------------------------------------
# The geometry union: SceneSpec's families plus any defined in lmee_hpc.spec.random.

def _scene_geometry_classes() -> list[type[BaseModel]]:
    return list(typing.get_args(SceneSpec.model_fields["geometry"].annotation))


def _extra_geometry_classes(known: list[type[BaseModel]]) -> list[type[BaseModel]]:
    try:
        mod = importlib.import_module("lmee_hpc.spec.random")
    except ModuleNotFoundError:
        return []
    except Exception as exc:  # a broken module must not take the whole job layer down
        log.warning("lmee_hpc.spec.random does not import (%s); random family unavailable", exc)
        return []
    extra = []
    for obj in vars(mod).values():
        if (isinstance(obj, type) and issubclass(obj, BaseModel) and obj not in known
                and obj.__module__ == mod.__name__ and "family" in obj.model_fields
                and typing.get_origin(obj.model_fields["family"].annotation) is typing.Literal):
            extra.append(obj)
    return extra


_GEOMETRY_CLASSES = _scene_geometry_classes()
_GEOMETRY_CLASSES += _extra_geometry_classes(_GEOMETRY_CLASSES)
FAMILIES: dict[str, type[BaseModel]] = {
    typing.get_args(c.model_fields["family"].annotation)[0]: c for c in _GEOMETRY_CLASSES}

AnyGeometry = Annotated[Union[tuple(_GEOMETRY_CLASSES)], Field(discriminator="family")]

if len(_GEOMETRY_CLASSES) > len(_scene_geometry_classes()):
    #: What one run is: a SceneSpec whose geometry union also holds the extra families.
    RunSpec: type[SceneSpec] = create_model(
        "RunSpec", __base__=SceneSpec, __doc__=SceneSpec.__doc__,
        geometry=(AnyGeometry, ...))
else:
    RunSpec = SceneSpec


# --------------------------------------------------------------------------------------------
# Job-level models

class Sweep(Strict):
    """Parameter lists that turn one job into many runs."""

    grid: dict[str, list[Any]] = Field(
        default_factory=dict,
        description="cartesian product: every combination of the listed values")
    zip: dict[str, list[Any]] = Field(
        default_factory=dict,
        description="lists taken in step (all the same length): the i-th run takes the i-th "
                    "value of each; combined with grid as a product")

    @model_validator(mode="after")
    def _non_empty(self):
        if not self.grid and not self.zip:
            raise ValueError("sweep: empty sweep (give sweep.grid and/or sweep.zip lists, or "
                             "drop the sweep key)")
        for part in ("grid", "zip"):
            for key, values in getattr(self, part).items():
                if not values:
                    raise ValueError(f"sweep.{part}.{key}: empty list")
                seen = []
                for v in values:
                    if v in seen and part == "grid":
                        raise ValueError(f"sweep.grid.{key}: duplicate value {v!r}")
                    seen.append(v)
        lengths = {k: len(v) for k, v in self.zip.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"sweep.zip: lists must have the same length, got {lengths}")
        both = set(self.grid) & set(self.zip)
        if both:
            raise ValueError(f"sweep: {sorted(both)} given in both grid and zip")
        return self


class SeedRange(Strict):
    """Seeds ``start, start + 1, …, start + count − 1``."""

    start: int = Field(0, ge=0, description="first seed")
    count: int = Field(..., ge=1, le=100000, description="number of seeds (runs per point)")


class Convergence(Strict):
    """Mesh levels for a convergence study: level i uses mesh.h / ratio**i, or (nested) the
    level-0 mesh refined i times."""

    levels: int = Field(3, ge=2, le=6, description="number of meshes")
    ratio: float = Field(2.0, gt=1, le=4, description="refinement ratio between levels (2 for "
                                                      "nested levels)")
    nested: bool = Field(False, description="level i is the mesh of level 0 (made with mesh.h, "
                                            "h_far) refined i times more (mesh.refine + i): "
                                            "nested meshes, ratio exactly 2, new boundary nodes "
                                            "on the CAD surfaces, rim cells ≤ mesh.rim_size × ρ "
                                            "on every level; false: a new mesh per level with "
                                            "mesh.h / ratio**i")

    @model_validator(mode="after")
    def _nested_ratio(self):
        if self.nested and self.ratio != 2.0:
            raise ValueError("convergence.ratio: nested levels halve the mesh size (ratio 2); "
                             "drop ratio or set it to 2")
        return self

    @model_serializer(mode="wrap")
    def _omit_not_nested(self, handler):
        # Left out at its default, so the id of every job without it is what it was before.
        d = handler(self)
        if isinstance(d, dict) and d.get("nested") is False:
            d.pop("nested")
        return d


class JobSpec(Strict):
    """A job: a scene template (SceneSpec fields at top level) and how to vary it."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$",
                      description="job label: letters, digits, '_', '.', '-' (≤ 100 chars)")
    description: str = Field("", max_length=2000, description="free text")
    geometry: AnyGeometry
    material: Material = Material()
    loading: Loading = Loading()
    mesh: MeshOptions = MeshOptions()
    solver: SolverOptions = SolverOptions()
    outputs: Outputs = Outputs()
    sweep: Sweep | None = Field(None, description="parameter lists → runs")
    seeds: list[int] | SeedRange | None = Field(
        None, description="seeds of a stochastic family: a list, or {start, count}")
    convergence: Convergence | None = Field(None, description="mesh levels per run")
    max_attempts: int = Field(3, ge=1, le=100, description="starts of a run before a lost lease "
                                                           "makes it FAILED")
    output_dir: str | None = Field(None, description="folder for this job's HDF5 files, relative "
                                                     "to the spec file's folder")

    @field_validator("seeds")
    @classmethod
    def _seed_list(cls, v):
        if isinstance(v, list):
            if not v:
                raise ValueError("empty seed list")
            if any(s < 0 for s in v):
                raise ValueError("seeds must be ≥ 0")
            if len(set(v)) != len(v):
                raise ValueError("duplicate seeds")
        return v

    @model_validator(mode="after")
    def _check_job(self):
        fam = self.geometry.family
        if self.seeds is not None and "seed" not in type(self.geometry).model_fields:
            raise ValueError(f"seeds: family '{fam}' is deterministic (its geometry has no seed "
                             f"field); drop seeds")
        paths = {}
        if self.sweep is not None:
            for part in ("grid", "zip"):
                for key in getattr(self.sweep, part):
                    path = resolve_parameter(type(self.geometry), key, f"sweep.{part}.{key}")
                    if path in paths:
                        raise ValueError(f"sweep.{part}.{key}: same parameter as "
                                         f"'{paths[path]}' (duplicate sweep key)")
                    paths[path] = key
        if self.convergence is not None and ("mesh", "h") in paths:
            raise ValueError("convergence: cannot be combined with a sweep over mesh.h")
        if self.convergence is not None and ("mesh", "refine") in paths:
            raise ValueError("convergence: cannot be combined with a sweep over mesh.refine")
        if (self.convergence is not None and self.convergence.nested
                and self.mesh.refine + self.convergence.levels - 1 > 4):
            raise ValueError(f"convergence.levels: nested levels refine up to mesh.refine + "
                             f"levels − 1 = {self.mesh.refine + self.convergence.levels - 1} "
                             f"times (at most 4: each refinement makes 8× the cells)")
        return self

    # ---------------------------------------------------------------------------------------

    def job_id(self) -> str:
        """sha256 of the canonical job spec (name included): the same file twice → same job.

        From result format 2 on the format is part of it (format 1 ids are as they always were),
        so a job file submitted again after a format change is a new job with new runs, beside
        the old one, instead of "already submitted".
        """
        tag = "lmee-job:" if RESULT_FORMAT_VERSION == 1 else f"lmee-job:v{RESULT_FORMAT_VERSION}:"
        return hashlib.sha256((tag + canonical_json(self.model_dump(mode="json")))
                              .encode()).hexdigest()

    def expand(self) -> list["RunPlan"]:
        """Every run of the job, each validated as a full scene.

        Returns:
            Runs in sweep order (grid keys outermost in the given order, then zip, seeds,
            convergence levels).

        Raises:
            SpecInvalid: one line per invalid run and field, naming the run's parameters.
        """
        base = {s: getattr(self, s).model_dump(mode="json") for s in _SCENE_SECTIONS}
        gcls = type(self.geometry)
        axes: list[list[dict[tuple[str, ...], Any]]] = []
        names: dict[tuple[str, ...], str] = {}
        if self.sweep is not None:
            for key, values in self.sweep.grid.items():
                path = resolve_parameter(gcls, key, key)
                names[path] = param_name(path)
                axes.append([{path: v} for v in values])
            if self.sweep.zip:
                zpaths = {key: resolve_parameter(gcls, key, key) for key in self.sweep.zip}
                for p in zpaths.values():
                    names[p] = param_name(p)
                n = len(next(iter(self.sweep.zip.values())))
                axes.append([{zpaths[k]: vals[i] for k, vals in self.sweep.zip.items()}
                             for i in range(n)])
        if self.seeds is not None:
            seeds = (self.seeds if isinstance(self.seeds, list)
                     else list(range(self.seeds.start, self.seeds.start + self.seeds.count)))
            names[("geometry", "seed")] = "seed"
            axes.append([{("geometry", "seed"): s} for s in seeds])
        if self.convergence is not None and self.convergence.nested:
            r0 = self.mesh.refine
            names[("mesh", "refine")] = "mesh.refine"
            axes.append([{("mesh", "refine"): r0 + i, ("__level__",): i}
                         for i in range(self.convergence.levels)])
        elif self.convergence is not None:
            h0, r = self.mesh.h, self.convergence.ratio
            names[("mesh", "h")] = "mesh.h"
            axes.append([{("mesh", "h"): h0 / r ** i, ("__level__",): i}
                         for i in range(self.convergence.levels)])

        plans, errors = [], []
        combos = list(itertools.product(*axes)) if axes else [()]
        for index, combo in enumerate(combos):
            doc = json.loads(json.dumps(base))
            overrides: dict[tuple[str, ...], Any] = {}
            for part in combo:
                overrides.update(part)
            level = overrides.pop(("__level__",), None)
            for path, value in overrides.items():
                doc[path[0]][path[1]] = value
            if level is not None:  # the study gives every level its estimate: no coarse solve
                doc["outputs"].pop("error_estimate", None)
                if self.convergence.nested and self.mesh.rim_size is None:
                    # one base mesh for all levels, level 0 included: a refined mesh's rim cap
                    doc["mesh"]["rim_size"] = NESTED_RIM_SIZE
            label = ", ".join(f"{names[p]}={v!r}" for p, v in overrides.items())
            where = f"run {index + 1} of {len(combos)}" + (f" ({label})" if label else "")
            try:
                scene = validate_scene(doc)
            except SpecInvalid as exc:
                errors.extend(f"{where}: {line}" for line in exc.message.splitlines())
                if len(errors) >= _MAX_REPORTED_ERRORS:
                    break
                continue
            params = family_params(scene)
            for path, value in overrides.items():
                params[names[path]] = _leaf(scene, path)
            if level is not None:
                params["level"] = level
            canon = canonical_json(scene.model_dump(mode="json"))
            plans.append(RunPlan(index=index, scene=scene, params=params, canonical=canon,
                                 run_id=run_id_of(canon), result_format=RESULT_FORMAT_VERSION))
        if errors:
            more = "" if len(errors) < _MAX_REPORTED_ERRORS else "\n(further errors not shown)"
            raise SpecInvalid("\n".join(errors[:_MAX_REPORTED_ERRORS]) + more)
        seen: dict[str, int] = {}
        for p in plans:
            if p.run_id in seen:
                raise SpecInvalid(f"sweep: runs {seen[p.run_id] + 1} and {p.index + 1} are the "
                                  f"same scene (duplicate sweep values)")
            seen[p.run_id] = p.index
        return plans

    def swept_names(self) -> list[str]:
        """Names of the varied parameters, as they appear in ``params``."""
        out = []
        if self.sweep is not None:
            for key in [*self.sweep.grid, *self.sweep.zip]:
                out.append(param_name(resolve_parameter(type(self.geometry), key, key)))
        if self.seeds is not None:
            out.append("seed")
        if self.convergence is not None:
            out += ["mesh.refine" if self.convergence.nested else "mesh.h", "level"]
        return out


@dataclass(frozen=True)
class RunPlan:
    """One expanded run.

    Attributes:
        index: position in the job's sweep order (0-based).
        scene: the validated scene handed to the pipeline.
        params: family parameters and swept values, flat, under the spec's own names.
        canonical: canonical JSON of the scene (sorted keys, defaults filled in).
        run_id: sha256 of ``canonical`` and the result-format version.
        result_format: that version (:data:`lmee_hpc.RESULT_FORMAT_VERSION`), stored with the run.
    """

    index: int
    scene: SceneSpec
    params: dict[str, Any] = field(hash=False)
    canonical: str
    run_id: str
    result_format: int


# --------------------------------------------------------------------------------------------
# Helpers

def canonical_json(obj: Any) -> str:
    """Canonical JSON text: sorted keys, no whitespace, NaN/inf refused."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False,
                      ensure_ascii=False)


def run_id_of(canonical: str) -> str:
    """A run's identity: sha256 of its canonical scene JSON and RESULT_FORMAT_VERSION."""
    return hashlib.sha256(f"lmee-run:v{RESULT_FORMAT_VERSION}:{canonical}".encode()).hexdigest()


def resolve_parameter(gcls: type[BaseModel], key: str, where: str) -> tuple[str, str]:
    """Turn a sweep key into a (section, field) path; ``k`` → ``("geometry", "k")``."""
    parts = key.split(".")
    if len(parts) == 1:
        name = parts[0]
        if name not in gcls.model_fields:
            fam = typing.get_args(gcls.model_fields["family"].annotation)[0]
            choices = ", ".join(f for f in gcls.model_fields if f != "family")
            raise ValueError(f"{where}: '{name}' is not a parameter of family '{fam}' (its "
                             f"parameters: {choices}); other fields take a dotted path such as "
                             f"material.mu or loading.lambda_max")
        path = ("geometry", name)
    elif len(parts) == 2:
        section, name = parts
        if section not in _SCENE_SECTIONS:
            raise ValueError(f"{where}: unknown section '{section}' (one of "
                             f"{', '.join(_SCENE_SECTIONS)})")
        model = gcls if section == "geometry" else SceneSpec.model_fields[section].annotation
        if name not in model.model_fields:
            raise ValueError(f"{where}: '{section}' has no field '{name}' (fields: "
                             f"{', '.join(model.model_fields)})")
        path = (section, name)
    else:
        raise ValueError(f"{where}: a sweep key is a parameter name or section.field")
    if path == ("geometry", "family"):
        raise ValueError(f"{where}: the family cannot be swept (one job, one family)")
    if path == ("geometry", "seed"):
        raise ValueError(f"{where}: use the top-level 'seeds' key for seeds")
    return path


def param_name(path: tuple[str, ...]) -> str:
    """Flat name of a parameter in ``params``: bare for geometry, dotted otherwise."""
    return path[1] if path[0] == "geometry" else ".".join(path)


def _leaf(scene: SceneSpec, path: tuple[str, ...]) -> Any:
    v = getattr(getattr(scene, path[0]), path[1])
    return v.model_dump(mode="json") if isinstance(v, BaseModel) else v


def family_params(scene: SceneSpec) -> dict[str, Any]:
    """The family's own scalar parameters (k, n, θ, …; not R, margin, near-tangent limits, nor
    the layout and electrode options at their defaults)."""
    g = scene.geometry
    omitted = getattr(type(g), "omitted_defaults", {})
    return {name: getattr(g, name) for name in type(g).model_fields
            if name not in _COMMON_GEOMETRY_FIELDS
            and isinstance(getattr(g, name), (int, float, str, bool))
            and not (name in omitted and getattr(g, name) == omitted[name])}


def _format_loc(loc: tuple) -> str:
    parts = [str(p) for p in loc]
    # Drop the discriminator tag pydantic inserts after 'geometry' ('geometry.linear.k' → 'geometry.k').
    if len(parts) > 1 and parts[0] == "geometry" and parts[1] in FAMILIES:
        parts = [parts[0]] + parts[2:]
    out = ""
    for p in parts:
        out += f"[{p}]" if p.isdigit() else (("." if out else "") + p)
    return out


def format_validation_error(exc: ValidationError) -> str:
    """One line per error: ``field.path: reason``."""
    lines = []
    for err in exc.errors(include_url=False):
        msg = err["msg"]
        for prefix in ("Value error, ", "Assertion failed, "):
            if msg.startswith(prefix):
                msg = msg[len(prefix):]
        loc = _format_loc(err["loc"])
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not a field of this section)"
        if not loc or msg.startswith(loc + ".") or msg.startswith(loc + ":"):
            lines.append(msg)
        else:
            lines.append(f"{loc}: {msg}")
    return "\n".join(lines)


def _non_finite(obj: Any, path: str = "") -> str | None:
    if isinstance(obj, float) and not math.isfinite(obj):
        return path
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = _non_finite(v, f"{path}.{k}" if path else str(k))
            if bad:
                return bad
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            bad = _non_finite(v, f"{path}[{i}]")
            if bad:
                return bad
    return None


def _to_json_text(doc: Any) -> str:
    return json.dumps(doc, default=str, allow_nan=True)


def validate_scene(doc: dict[str, Any]) -> SceneSpec:
    """Validate one scene document strictly (JSON types: no '1.7' strings for numbers).

    Raises:
        SpecInvalid: naming each field at fault.
    """
    bad = _non_finite(doc)
    if bad:
        raise SpecInvalid(f"{_format_loc(tuple(bad.split('.')))}: must be a finite number")
    try:
        return RunSpec.model_validate_json(_to_json_text(doc), strict=True)
    except ValidationError as exc:
        raise SpecInvalid(format_validation_error(exc)) from None


# --------------------------------------------------------------------------------------------
# Files

class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys in a mapping (PyYAML keeps the last silently)."""


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                "while reading a mapping", node.start_mark,
                f"duplicate key {key!r} (first at line {seen[key] + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_mapping)


def parse_text(text: str, source: str = "<spec>", fmt: str | None = None) -> Any:
    """Parse YAML or JSON text (``fmt`` 'json'/'yaml', or guessed from ``source``'s suffix).

    Raises:
        SpecInvalid: syntax errors with line and column numbers.
    """
    if fmt is None:
        fmt = "json" if source.lower().endswith(".json") else "yaml"
    if fmt == "json":
        try:
            return json.loads(text, object_pairs_hook=_unique_pairs)
        except json.JSONDecodeError as exc:
            raise SpecInvalid(f"{source}: JSON syntax error at line {exc.lineno}, column "
                              f"{exc.colno}: {exc.msg}") from None
        except ValueError as exc:
            raise SpecInvalid(f"{source}: {exc}") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise SpecInvalid(f"{source}: YAML syntax error{at}: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:
        raise SpecInvalid(f"{source}: YAML error: {exc}") from None


def _unique_pairs(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def safe_relative(base: Path, rel: str, what: str) -> Path:
    """Resolve ``rel`` against ``base``; refuse absolute paths and paths that leave ``base``.

    Raises:
        SpecInvalid: naming ``what``.
    """
    p = Path(rel)
    if p.is_absolute() or rel.startswith("~"):
        raise SpecInvalid(f"{what}: absolute path '{rel}' not allowed (give a path relative to "
                          f"the spec's folder)")
    full = (base / p).resolve()
    root = base.resolve()
    if full != root and root not in full.parents:
        raise SpecInvalid(f"{what}: path '{rel}' leaves the spec's folder")
    return full


def _read_centres(path: Path, what: str) -> tuple[list[list[float]], list[float] | None]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise SpecInvalid(f"{what}: cannot read '{path.name}': {exc.strerror}") from None
    if path.suffix.lower() in (".json", ".yaml", ".yml"):
        data = parse_text(text, str(path.name))
        rows = data.get("centres") if isinstance(data, dict) else data
        radii = data.get("radii") if isinstance(data, dict) else None
        if not isinstance(rows, list):
            raise SpecInvalid(f"{what}: expected a list of [x, y, z] centres")
        return rows, radii
    rows, radii = [], []
    for n, rec in enumerate(csv.reader(io.StringIO(text)), start=1):
        rec = [c.strip() for c in rec if c.strip()]
        if not rec or rec[0].startswith("#"):
            continue
        try:
            vals = [float(c) for c in rec]
        except ValueError:
            if n == 1:  # header line
                continue
            raise SpecInvalid(f"{what}: line {n}: not numbers: {rec}") from None
        if len(vals) not in (3, 4):
            raise SpecInvalid(f"{what}: line {n}: expected x, y, z[, r], got {len(vals)} values")
        rows.append(vals[:3])
        radii.append(vals[3] if len(vals) == 4 else None)
    if all(r is None for r in radii):
        return rows, None
    if any(r is None for r in radii):
        raise SpecInvalid(f"{what}: give a radius on every line or on none")
    return rows, radii


def job_from_data(data: Any, base_dir: Path | None = None,
                  source: str = "<spec>") -> tuple[JobSpec, Path | None]:
    """Validate a parsed job document.

    Args:
        data: the parsed YAML/JSON document.
        base_dir: folder that relative paths (centres_file, output_dir) are resolved against;
            None forbids such paths.
        source: file name used in messages.

    Returns:
        The job spec and the resolved output folder (None if not given).
    """
    if not isinstance(data, dict):
        raise SpecInvalid(f"{source}: a job spec is a mapping of keys (name, geometry, ...), got "
                          f"{type(data).__name__}")
    data = dict(data)
    geom = data.get("geometry")
    if isinstance(geom, dict) and "centres_file" in geom:
        geom = dict(geom)
        rel = geom.pop("centres_file")
        if not isinstance(rel, str):
            raise SpecInvalid("geometry.centres_file: must be a path string")
        if "centres" in geom:
            raise SpecInvalid("geometry.centres_file: give centres or centres_file, not both")
        if base_dir is None:
            raise SpecInvalid("geometry.centres_file: only allowed in a spec file")
        centres, radii = _read_centres(safe_relative(base_dir, rel, "geometry.centres_file"),
                                       "geometry.centres_file")
        geom["centres"] = centres
        if radii is not None and "radii" not in geom:
            geom["radii"] = radii
        data["geometry"] = geom
    out = None
    if isinstance(data.get("output_dir"), str):
        if base_dir is None:
            raise SpecInvalid("output_dir: only allowed in a spec file")
        out = safe_relative(base_dir, data["output_dir"], "output_dir")
    bad = _non_finite(data)
    if bad:
        raise SpecInvalid(f"{_format_loc(tuple(bad.split('.')))}: must be a finite number")
    try:
        job = JobSpec.model_validate_json(_to_json_text(data), strict=True)
    except ValidationError as exc:
        raise SpecInvalid(format_validation_error(exc)) from None
    return job, out


def load_job(path: str | Path) -> tuple[JobSpec, Path | None]:
    """Read and validate a job file (``.json`` is JSON, anything else YAML).

    Returns:
        The job spec and the resolved output folder (None if not given).

    Raises:
        SpecInvalid: syntax errors (with line numbers) and invalid fields (with their path).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecInvalid(f"{path}: cannot read: {exc.strerror}") from None
    data = parse_text(text, path.name)
    return job_from_data(data, path.parent, path.name)


def job_schema() -> dict[str, Any]:
    """JSON Schema of a job file."""
    schema = JobSpec.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://lmee-hpc.invalid/schemas/jobspec.schema.json"
    return schema

"""gmsh (OpenCASCADE) scene → DOLFINx mesh with cell and facet tags.

The only module of the package that imports gmsh. The model is built in units of R (OCC's
absolute tolerances are ~1e-7, so metres at the micro-scale would break it); the physics works in
these units too and scales results afterwards.

Route: spheres of each connected cluster are fused (:mod:`.lm`: spheres oriented away from OCC's
pole/seam trouble, fused in spatially compact batches, each fuse checked against the analytic
union volume of its droplets and retried if it fails), clipped to the box (intersection), then
the box is fragmented by the clipped liquid metal so the two phases share the interface. After
the booleans the volumes are checked:

* the fragments' volumes add up to the box volume;
* the liquid-metal volume equals the analytic volume of the clipped union of spheres;
* the number of liquid-metal volumes equals the number of connected clusters.

Any miss raises :class:`MeshFailed` naming the check, rather than meshing garbage.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI

from .. import compat
from ..errors import MeshFailed
from ..geometry.scene import Scene
from ..spec.scene import MeshOptions
from . import tags as T
from .lm import CLEARANCE_OK, SEAM_OK, add_rims, fuse_cluster, sphere_frames
from .refine import refine

log = logging.getLogger(__name__)

#: relative tolerance of the CAD volume checks (OCC's mass properties are accurate to ~1e-9).
CAD_VOLUME_RTOL = 1e-6
#: allowed relative deficit of the meshed LM volume: a polyhedral sphere with edge h loses about
#: h²/6 of its volume (chord sag); 1.0·h² leaves room for coarse necks without hiding a lost piece.
MESH_VOLUME_FACTOR = 1.0


@dataclass
class MeshedScene:
    """A meshed scene, distributed over ``comm``. Lengths in units of R.

    Attributes:
        mesh: the DOLFINx mesh.
        cell_tags: ELASTOMER or LM_BASE + cluster index.
        facet_tags: see :mod:`lmee_hpc.mesh.tags`.
        mirror: mirror planes cut away (the mesh is 1/2^len(mirror) of the scene).
        lm_clusters: cell tag of each connected LM volume.
        box_lo, box_hi: corners of the meshed (possibly reduced) box.
        volumes: CAD and mesh volumes of both phases (reduced model).
        gmsh_version: version string of the gmsh library used.
        seconds: wall time of CAD + meshing on the meshing rank.
        stages: seconds per meshing stage on the meshing rank (``fuse``, ``clip_fragment``,
            ``checks``, ``generate``) and ``distribute`` (gmsh model → distributed DOLFINx mesh).
        rims: the :class:`~lmee_hpc.geometry.rims.Ring` of every neck, in the order of
            ``scene.links`` (ρ = 0 where the neck is sharp).
        info: ``rotated_spheres`` (spheres turned away from gmsh's default orientation),
            ``fuse_retries`` (fuses redone part by part), ``lm_volumes``, ``mesh_nodes``;
            ``small_features`` (short curves and small faces refined) with ``feature_size``.
    """

    mesh: object
    cell_tags: object
    facet_tags: object
    mirror: tuple[str, ...]
    lm_clusters: tuple[int, ...]
    box_lo: np.ndarray
    box_hi: np.ndarray
    volumes: dict[str, float] = field(default_factory=dict)
    gmsh_version: str = ""
    seconds: float = 0.0
    stages: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    rims: tuple = ()

    @property
    def symmetry_factor(self) -> int:
        """Full-scene quantity = symmetry_factor × reduced-model quantity (volumes, forces, power)."""
        return 2 ** len(self.mirror)


def _clusters(scene: Scene) -> list[list[int]]:
    """Connected components of the overlap graph (each becomes one LM volume)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = scene.n_droplets
    if n == 0:
        return []
    links = np.asarray(scene.links, dtype=np.int64).reshape(-1, 2)
    g = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    ncomp, label = connected_components(g, directed=False)
    return [list(np.flatnonzero(label == c)) for c in range(ncomp)]


def _analytic_lm_volume(scene: Scene, lo, hi, rings=()) -> tuple[float, float, float]:
    """Exact LM volume of the clipped union of spheres plus the rims (R³), the error of the
    rims' share (:func:`lmee_hpc.geometry.rims.rims_volume`) and the allowance for OCC's mass
    properties of meeting rims (``MEETING_MASS_ALLOWANCE`` of their volume)."""
    if scene.cylinder_radius is not None:
        r = scene.cylinder_radius
        frac = 1.0 / 2 ** sum(1 for a in (1, 2) if lo[a] >= 0.0)  # mirror cuts through the axis
        return math.pi * r * r * (hi[0] - lo[0]) * frac, 0.0, 0.0
    from ..geometry.rims import MEETING_MASS_ALLOWANCE, rims_volume
    from ..geometry.volume import union_volume
    rings = list(rings)
    gains, err = rims_volume(rings, scene.centres, scene.radii, lo, hi)
    allow = MEETING_MASS_ALLOWANCE * sum(g for g, r in zip(gains, rings) if r.meets)
    return float(union_volume(scene.centres, scene.radii, lo, hi)) + float(gains.sum()), err, allow


def _remove_free_entities(gmsh) -> None:
    """Remove surfaces, curves and points that bound nothing (the rim rings' generating faces
    and arc centres): gmsh would mesh them into nodes and facets of no cell."""
    for dim in (2, 1, 0):
        free = [(dim, t) for _, t in gmsh.model.getEntities(dim)
                if not len(gmsh.model.getAdjacencies(dim, t)[0])]
        if free:
            gmsh.model.occ.remove(free)
            gmsh.model.occ.synchronize()


def small_features(gmsh, interface_surfaces: list[int], h: float) -> tuple[list[int], list[int]]:
    """The interface's CAD curves shorter than h/2 and surfaces of area below (h/2)² (gmsh
    tags): the slivers' seeds where rims meet a third droplet. Degenerate curves (the spheres'
    poles, of length 0) are not features."""
    occ = gmsh.model.occ
    small_s = [s for s in interface_surfaces if occ.getMass(2, s) < (0.5 * h) ** 2]
    curves = set()
    for s in interface_surfaces:
        curves.update(abs(c) for _, c in gmsh.model.getBoundary([(2, s)], oriented=False))
    small_c = sorted(c for c in curves if 1e-9 < occ.getMass(1, c) < 0.5 * h)
    return small_c, small_s


def _feature_fields(gmsh, opts: MeshOptions, curves: list[int], surfaces: list[int]) -> list[int]:
    """Threshold fields of size ``feature_size``·h at the small features, graded to h at 2 h."""
    if not curves and not surfaces:
        return []
    f = gmsh.model.mesh.field
    dist = f.add("Distance")
    if curves:
        f.setNumbers(dist, "EdgesList", curves)
    if surfaces:
        f.setNumbers(dist, "FacesList", surfaces)
    thr = f.add("Threshold")
    f.setNumber(thr, "InField", dist)
    f.setNumber(thr, "SizeMin", opts.feature_size * opts.h)
    f.setNumber(thr, "SizeMax", opts.h_far)
    f.setNumber(thr, "DistMin", 0.5 * opts.feature_size * opts.h)
    f.setNumber(thr, "DistMax", 2.0 * opts.h)
    return [thr]


def _mesh_sizes(gmsh, opts: MeshOptions, interface_surfaces: list[int], rings) -> dict | None:
    """Size field: h at LM surfaces growing to h_far, finer balls at every neck (and its rim),
    and, with ``opts.feature_size``, finer cells at the small features, whose counts it returns
    (None without the option)."""
    f = gmsh.model.mesh.field
    fields = []
    if interface_surfaces:
        dist = f.add("Distance")
        f.setNumbers(dist, "FacesList", interface_surfaces)
        thr = f.add("Threshold")
        f.setNumber(thr, "InField", dist)
        f.setNumber(thr, "SizeMin", opts.h)
        f.setNumber(thr, "SizeMax", opts.h_far)
        f.setNumber(thr, "DistMin", 0.25 * opts.h)
        f.setNumber(thr, "DistMax", 0.25 * opts.h + 3.0 * max(opts.h_far - opts.h, 0.0))
        fields.append(thr)
    for ring in rings:
        c = np.asarray(ring.origin) + ring.x_i * np.asarray(ring.axis)
        waist = ring.centre[1] - ring.rho if ring.rho > 0.0 else ring.a
        size = min(opts.neck_refinement * opts.h, max(0.5 * waist, 0.02))
        if opts.rim_cap is not None and ring.rho > 0.0:
            # refined meshes: a rim resolved by its cells takes its new nodes without folding
            size = min(size, opts.rim_cap * ring.rho)
        if size >= opts.h * 0.999:
            continue
        reach = ring.a
        if ring.rho > 0.0:
            ends = np.array([ring.y_i, ring.y_j])
            reach = max(reach, float(np.max(np.hypot(ends[:, 0] - ring.x_i, ends[:, 1]))))
        ball = f.add("Ball")
        f.setNumber(ball, "Radius", reach + 2 * size)
        f.setNumber(ball, "Thickness", 2 * opts.h)
        f.setNumber(ball, "VIn", size)
        f.setNumber(ball, "VOut", opts.h_far)
        f.setNumber(ball, "XCenter", float(c[0]))
        f.setNumber(ball, "YCenter", float(c[1]))
        f.setNumber(ball, "ZCenter", float(c[2]))
        fields.append(ball)
    features = None
    if opts.feature_size is not None:
        curves, surfaces = small_features(gmsh, interface_surfaces, opts.h)
        fields += _feature_fields(gmsh, opts, curves, surfaces)
        features = {"curves": len(curves), "surfaces": len(surfaces)}
    if not fields:
        const = f.add("MathEval")
        f.setString(const, "F", repr(float(opts.h_far)))
        fields.append(const)
    mn = f.add("Min")
    f.setNumbers(mn, "FieldsList", fields)
    f.setAsBackgroundMesh(mn)
    for name in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                 "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(name, 0)
    return features


def _build_model(gmsh, scene: Scene, opts: MeshOptions, lo, hi, rings: list, stages: dict,
                 info: dict, centre_planes: bool = False, surface_algorithm: int = 6
                 ) -> tuple[dict, list[int]]:
    """Build and mesh the CAD model on this rank; returns (volumes, LM cluster tags).

    ``rings`` (the planned rims, one per link) is updated in place where OCC needed a smaller ρ.
    ``centre_planes``: see :func:`~lmee_hpc.mesh.lm.sphere_frames`.
    """
    occ = gmsh.model.occ
    t0 = time.perf_counter()
    clusters = _clusters(scene)
    lm_inputs: list[tuple[int, int]] = []
    if scene.cylinder_radius is not None:
        L = hi[0] - lo[0]
        cyl = occ.addCylinder(lo[0] - 1.0, 0, 0, L + 2.0, 0, 0, scene.cylinder_radius)
        lm_inputs = [(3, cyl)]
        expected_clusters = [None]
    else:
        frames = sphere_frames(scene.centres, scene.radii, scene.links, lo, hi,
                               seam_ok=CLEARANCE_OK if scene.family == "random" else SEAM_OK,
                               centre_planes=centre_planes)
        info["rotated_spheres"] = frames.rotated
        info["fuse_retries"] = 0
        from ..geometry.rims import ring_gain
        big_lo = (scene.centres - scene.radii[:, None]).min(axis=0) - 1.0
        big_hi = (scene.centres + scene.radii[:, None]).max(axis=0) + 1.0
        def gain(ring, earlier):
            return ring_gain(ring, earlier, scene.centres, scene.radii, big_lo, big_hi)

        for members in clusters:
            dimtags, retries = fuse_cluster(occ, scene.centres, scene.radii, members, frames)
            own = set(members)
            mine = [k for k, r in enumerate(rings) if r.rho > 0.0 and r.i in own]
            if mine:
                dimtags, built = add_rims(occ, dimtags, [rings[k] for k in mine], gain)
                for k, ring in zip(mine, built):
                    rings[k] = ring
            lm_inputs += dimtags
            info["fuse_retries"] += retries
        expected_clusters = clusters
    if not lm_inputs:
        raise MeshFailed("scene has no liquid metal")
    t1 = time.perf_counter()
    stages["fuse"] = t1 - t0
    box = occ.addBox(*lo, *(hi - lo))
    clipper = occ.addBox(*lo, *(hi - lo))
    clipped, _ = occ.intersect(lm_inputs, [(3, clipper)])
    out, out_map = occ.fragment([(3, box)], clipped)
    occ.synchronize()
    _remove_free_entities(gmsh)
    t2 = time.perf_counter()
    stages["clip_fragment"] = t2 - t1
    lm_vols = sorted({t for m in out_map[1:] for (d, t) in m if d == 3})
    el_vols = sorted({t for (d, t) in out_map[0] if d == 3} - set(lm_vols))

    box_vol = float(np.prod(hi - lo))
    mass = {t: occ.getMass(3, t) for (_, t) in out}
    total = sum(mass.values())
    if abs(total - box_vol) > CAD_VOLUME_RTOL * box_vol:
        raise MeshFailed(f"CAD fragments do not fill the box: {total:.9g} vs {box_vol:.9g} (R³)",
                         check="box volume")
    v_lm_cad = sum(mass[t] for t in lm_vols)
    v_lm_exact, v_rim_err, v_allow = _analytic_lm_volume(scene, lo, hi, rings)
    if abs(v_lm_cad - v_lm_exact) > 1e-5 * v_lm_exact + 4.0 * v_rim_err + v_allow:
        what = "union of spheres plus rims" if any(r.rho > 0 for r in rings) else "union"
        raise MeshFailed(f"liquid-metal CAD volume {v_lm_cad:.9g} differs from the analytic {what} "
                         f"{v_lm_exact:.9g} (R³): a boolean lost or added a piece",
                         check="LM volume")
    if len(lm_vols) != len(expected_clusters):
        raise MeshFailed(f"{len(lm_vols)} liquid-metal volumes after the booleans, expected "
                         f"{len(expected_clusters)} connected clusters", check="LM count")
    if not el_vols:
        raise MeshFailed("no elastomer volume left after the booleans", check="elastomer")

    # Physical groups: cells.
    gmsh.model.addPhysicalGroup(3, el_vols, T.ELASTOMER)
    for c, t in enumerate(lm_vols):
        gmsh.model.addPhysicalGroup(3, [t], T.LM_BASE + c)
    # Facets, classified by position and by the volumes on either side.
    lm_set = set(lm_vols)
    groups: dict[int, list[int]] = {}
    # OCC widens bounding boxes by its edge tolerances (~1e-5 R on the filleted necks' curves)
    eps = 1e-5 * max(1.0, float(np.max(np.abs(hi - lo))))
    interface = []
    for _, s in gmsh.model.getEntities(2):
        up, _ = gmsh.model.getAdjacencies(2, s)
        sides = {("lm" if v in lm_set else "el") for v in up}
        xmin, ymin, zmin, xmax, ymax, zmax = gmsh.model.getBoundingBox(2, s)
        on = lambda a, v: abs(a - v) < eps  # noqa: E731
        is_lm = sides == {"lm"}
        if on(xmin, lo[0]) and on(xmax, lo[0]):
            tag = T.LEFT_LM if is_lm else T.LEFT_EL
        elif on(xmin, hi[0]) and on(xmax, hi[0]):
            tag = T.RIGHT_LM if is_lm else T.RIGHT_EL
        elif len(sides) == 2:
            tag = T.INTERFACE
            interface.append(s)
        elif on(ymin, 0.0) and on(ymax, 0.0) and on(lo[1], 0.0):
            tag = T.SYM_Y
        elif on(zmin, 0.0) and on(zmax, 0.0) and on(lo[2], 0.0):
            tag = T.SYM_Z
        else:
            tag = T.OUTER
        groups.setdefault(tag, []).append(s)
    for tag, surfs in groups.items():
        gmsh.model.addPhysicalGroup(2, surfs, tag)

    info["lm_volumes"] = len(lm_vols)
    features = _mesh_sizes(gmsh, opts, interface, rings)
    if features is not None:
        info["small_features"] = features
    t3 = time.perf_counter()
    stages["checks"] = t3 - t2
    gmsh.option.setNumber("Mesh.Algorithm", surface_algorithm)
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    gmsh.option.setNumber("Mesh.ElementOrder", 1 if opts.refine else opts.order)
    gmsh.option.setNumber("Mesh.Optimize", 1)
    try:
        gmsh.model.mesh.generate(3)
        info["refine"] = refine(gmsh, opts.refine, opts.order)
    except Exception as exc:  # gmsh raises a bare Exception with its log line
        raise MeshFailed(f"gmsh could not mesh the scene: {exc}", check="generate") from exc
    stages["generate"] = time.perf_counter() - t3
    info["mesh_nodes"] = int(len(gmsh.model.mesh.getNodes()[0]))
    vols = {"box": box_vol, "lm_cad": v_lm_cad, "lm_exact": v_lm_exact, "rims_error": v_rim_err,
            "rims_occ_allowance": v_allow,
            "elastomer_cad": sum(mass[t] for t in el_vols)}
    return vols, [T.LM_BASE + c for c in range(len(lm_vols))]


#: Surface algorithms (gmsh's numbers) tried in turn: Frontal-Delaunay, then Delaunay and
#: MeshAdapt, where the tetrahedral step finds the surface mesh self-intersecting.
SURFACE_ALGORITHMS = (6, 5, 1)


def _build_with_retries(gmsh, scene, opts, lo, hi, rings, stages, info, mirror, restart):
    """:func:`_build_model`, built once more from the start for two known failures
    (``restart()`` gives a fresh gmsh session: after a failed ``generate`` gmsh meshes nothing
    more in the same session, not even a new model):

    * the LM volume check of a mirrored scene fails: a rotated sphere may put a pole or its
      seam on a mirror plane, which the clip then cuts through (two nearly coincident droplets,
      pair k = 0.3, θ = 30° and 90°, came out 5e-5 off the analytic union); built again with the
      mirror planes counted in the choice of sphere frames (``info["frame_retry"]``);
    * the tetrahedral step refuses the surface mesh ("Invalid boundary mesh (overlapping
      facets)": Frontal-Delaunay left two facets of nearby surfaces crossing where a rim meets a
      sphere at a small angle; sawtooth k = 1.874, θ = 62.1°): built again with the next
      algorithm of :data:`SURFACE_ALGORITHMS` (``info["surface_algorithm"]``).

    Scenes that mesh at the first try are built exactly as before."""
    centre_planes, algorithms = False, list(SURFACE_ALGORITHMS)
    while True:
        try:
            return _build_model(gmsh, scene, opts, lo, hi, rings, stages, info,
                                centre_planes=centre_planes, surface_algorithm=algorithms[0])
        except MeshFailed as exc:
            check = exc.context.get("check")
            if check == "LM volume" and mirror and not centre_planes:
                log.info("mesh: %s; building again with the mirror planes in the choice "
                         "of sphere frames", exc.message)
                centre_planes = True
                retry = {"frame_retry": 1}
            elif (check == "generate" and "boundary mesh" in exc.message
                  and len(algorithms) > 1):
                algorithms.pop(0)
                log.info("mesh: %s; building again with surface algorithm %d", exc.message,
                         algorithms[0])
                retry = {"surface_algorithm": algorithms[0]}
            else:
                raise
        kept = {k: info[k] for k in ("frame_retry", "surface_algorithm") if k in info}
        restart()
        stages.clear()
        info.clear()
        info.update(kept, **retry)


def plan_scene_rims(scene: Scene, opts: MeshOptions) -> list:
    """The rim of every neck of ``scene`` for ``opts.neck_fillet`` (pure geometry)."""
    from ..geometry.rims import plan_rims
    if scene.cylinder_radius is not None:
        return []
    return plan_rims(scene.centres, scene.radii, scene.links, opts.neck_fillet, scene.g_min,
                     scene.mirror if opts.symmetry == "auto" else ())


def build_mesh(scene: Scene, opts: MeshOptions, comm: MPI.Comm = MPI.COMM_WORLD) -> MeshedScene:
    """Mesh ``scene`` and distribute it over ``comm`` (collective).

    Mirror planes listed in ``scene.mirror`` are used when ``opts.symmetry == "auto"``: the box is
    cut at y = 0 and/or z = 0 and the cut faces are tagged SYM_Y / SYM_Z.

    Raises:
        MeshFailed: a boolean or volume check failed, or gmsh could not mesh.
    """
    import gmsh

    mirror, lo, hi = scene.reduced_box(opts.symmetry)
    for axis, name in ((1, "y"), (2, "z")):
        if name in mirror and not (scene.box_lo[axis] < 0.0 < scene.box_hi[axis]):
            raise MeshFailed(f"mirror plane {name} = 0 is not inside the box", check="mirror")
    t0 = time.perf_counter()
    err = None
    vols, lm_tags, stages, info, rings = {}, [], {}, {}, []
    # gmsh installs a SIGINT handler unless told not to; workers own their signals.
    kwargs = {"interruptible": False} if _gmsh_accepts_interruptible(gmsh) else {}

    def start() -> None:
        gmsh.initialize(**kwargs)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("scene")

    def restart() -> None:
        gmsh.finalize()
        start()

    start()
    try:
        if comm.rank == 0:
            try:
                rings = plan_scene_rims(scene, opts)
                vols, lm_tags = _build_with_retries(gmsh, scene, opts, lo, hi, rings, stages,
                                                    info, mirror, restart)
            except MeshFailed as exc:
                err = exc
            except Exception as exc:  # OCC boolean failures surface as generic exceptions
                err = MeshFailed(f"gmsh/OpenCASCADE failed: {exc}", check="boolean")
        err = comm.bcast(err, root=0)
        if err is not None:
            raise err
        vols, lm_tags, stages, info, rings = comm.bcast((vols, lm_tags, stages, info, rings),
                                                        root=0)
        t1 = time.perf_counter()
        mesh, cell_tags, facet_tags = compat.model_to_mesh(gmsh.model, comm, 0, gdim=3)
        stages["distribute"] = comm.bcast(time.perf_counter() - t1, root=0)
    finally:
        gmsh.finalize()
    seconds = comm.bcast(time.perf_counter() - t0, root=0)
    ms = MeshedScene(mesh=mesh, cell_tags=cell_tags, facet_tags=facet_tags, mirror=mirror,
                     lm_clusters=tuple(lm_tags), box_lo=lo, box_hi=hi, volumes=vols,
                     gmsh_version=gmsh.__version__, seconds=seconds, stages=stages, info=info,
                     rims=tuple(rings))
    check_mesh_volumes(ms, opts)
    return ms


def _gmsh_accepts_interruptible(gmsh) -> bool:
    import inspect
    try:
        return "interruptible" in inspect.signature(gmsh.initialize).parameters
    except (TypeError, ValueError):
        return False


def cell_volumes(ms: MeshedScene) -> dict[int, float]:
    """Volume per cell tag of the (reduced) mesh, summed over ranks (collective)."""
    import ufl
    from dolfinx import fem

    dx = ufl.Measure("dx", domain=ms.mesh, subdomain_data=ms.cell_tags)
    one = fem.Constant(ms.mesh, compat.ScalarType(1.0))
    out = {}
    for tag in (T.ELASTOMER, *ms.lm_clusters):
        local = fem.assemble_scalar(fem.form(one * dx(tag)))
        out[tag] = ms.mesh.comm.allreduce(local, op=MPI.SUM)
    return out


def check_mesh_volumes(ms: MeshedScene, opts: MeshOptions) -> None:
    """Meshed volumes: both phases fill the box exactly; LM within the chord-sag allowance."""
    v = cell_volumes(ms)
    total = sum(v.values())
    box = ms.volumes["box"]
    if abs(total - box) > 1e-9 * box:
        hint = ("; the refinement moved new surface nodes past their neighbours (the base "
                "mesh is too coarse for the surface's curvature: lower mesh.h)"
                if opts.refine else "")
        raise MeshFailed(f"mesh volume {total:.9g} does not fill the box {box:.9g} (R³){hint}",
                         check="mesh box volume")
    v_lm = sum(v[t] for t in ms.lm_clusters)
    exact = ms.volumes["lm_exact"]
    rel = abs(v_lm - exact) / exact
    ms.volumes["lm_mesh"] = v_lm
    ms.volumes["lm_mesh_rel_error"] = rel
    if rel > MESH_VOLUME_FACTOR * opts.h ** 2:
        raise MeshFailed(f"meshed liquid-metal volume is off by {rel:.2%} of the exact union "
                         f"(allowed {MESH_VOLUME_FACTOR * opts.h ** 2:.2%} at h = {opts.h} R)",
                         check="mesh LM volume")

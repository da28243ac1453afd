"""Fields of a run for ParaView: P1 point data and cell means on the liquid metal and the elastomer.

At each recorded state (the reference state λ = 1 and every reported load step) a
:class:`FieldRecorder` gathers, on rank 0, for two parts of the meshed scene:

``lm``
    the liquid-metal submesh of the electrostatics: ``displacement`` (P2 → P1, in R),
    ``pressure`` (the cluster's pressure P_c for the fluid cavity, the LM pressure field for the
    soft solid; / μ, positive in compression), ``potential`` (P2 → P1; 0 and 1 on the
    electrodes), and per cell ``current_density`` |j| and ``det_F``;
``elastomer``
    the elastomer cells of the mechanics mesh: ``displacement``, ``pressure`` (p_e / μ) and per
    cell ``det_F``.

Point data are the values of the P1 interpolant (for a P2 field: its values at the vertices);
cell data are means over the reference cell, from the degree-4 quadrature rule (the cells are
affine, so the weights are the rule's). The current density in the deformed liquid metal is

    j = −σ ∇ₓφ = −σ F⁻ᵀ ∇_X φ,    |j| = σ |F⁻ᵀ ∇_X φ|,

with φ solved on the reference mesh (x = X + u, ∇_X φ = Fᵀ ∇ₓφ); dimensionless (σ = 1, V = 1,
lengths / R), i.e. in units of σV/R. Geometry is the reference configuration in R: the deformed
body is X + displacement.

Collective over the mesh's communicator: every rank calls :meth:`FieldRecorder.record` at the
same states; the arrays exist on rank 0 only (:meth:`FieldRecorder.fields`), in one global
vertex numbering per part, and are independent of the number of ranks up to that numbering.
"""

from __future__ import annotations

import numpy as np
import ufl
from dolfinx import fem

from .. import compat
from ..mesh import tags as T
from .kinematics import deformation_gradient

#: Layout version of the ``/fields`` group of a run's HDF5 file.
FIELDS_FORMAT = "lmee-fields-1"

#: Quadrature degree of the cell means (|j| and det F of a P2 map are smooth per cell).
MEAN_DEGREE = 4


def _cell_mean(expr, mesh, cells: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Mean of a compiled scalar expression over each of ``cells`` (affine cells)."""
    if len(cells) == 0:
        return np.zeros(0)
    vals = compat.eval_expression(expr, mesh, cells).reshape(len(cells), -1)
    return vals @ weights / weights.sum()


class _Part:
    """One output mesh: P1 spaces on ``mesh``, the owned ``cells`` written, their vertices in a
    global numbering (collective)."""

    def __init__(self, name: str, mesh, cells: np.ndarray):
        self.name = name
        self.mesh = mesh
        self.comm = mesh.comm
        self.cells = np.asarray(cells, dtype=np.int32)
        self.S1 = compat.function_space(mesh, compat.element(mesh, "Lagrange", 1))
        self.V1 = compat.function_space(mesh, compat.element(mesh, "Lagrange", 1, shape=(3,)))
        imap = self.S1.dofmap.index_map
        self.n_own = imap.size_local
        offset = imap.local_range[0]
        ghosts = np.asarray(imap.ghosts, dtype=np.int64)
        # 4 P1 dofs per tetrahedron (stated, so that a rank without cells still has 4 columns)
        local = compat.dofmap_array(self.S1.dofmap)[self.cells].astype(np.int64).reshape(-1, 4)
        topo = local + offset
        is_ghost = local >= self.n_own
        topo[is_ghost] = ghosts[local[is_ghost] - self.n_own]
        xs = self.S1.tabulate_dof_coordinates()
        # the vector P1 space numbers its nodes as the scalar one: values share one geometry
        if not np.allclose(self.V1.tabulate_dof_coordinates()[:self.n_own], xs[:self.n_own]):
            raise RuntimeError("P1 vector and scalar spaces number their nodes differently")
        self.own_ids = offset + np.arange(self.n_own, dtype=np.int64)
        self.n_global = imap.size_global
        topos = self.comm.gather(topo, root=0)
        coords = self.comm.gather(xs[:self.n_own].copy(), root=0)
        ids = self.comm.gather(self.own_ids, root=0)
        self.geometry = self.topology = self.used = None
        if self.comm.rank == 0:
            topology = np.vstack(topos) if topos else np.zeros((0, 4), dtype=np.int64)
            dense = np.zeros((self.n_global, 3))
            dense[np.concatenate(ids)] = np.vstack(coords)
            self.used = np.unique(topology)
            renumber = np.full(self.n_global, -1, dtype=np.int64)
            renumber[self.used] = np.arange(len(self.used))
            self.topology = renumber[topology]
            self.geometry = dense[self.used]
        self.steps: list[dict[str, np.ndarray]] = []

    def gather_point(self, f: fem.Function, shape: int) -> np.ndarray | None:
        """The P1 values of ``f`` (on S1, shape 1, or V1, shape 3) at the part's vertices, on
        rank 0 (collective)."""
        vals = f.x.array.reshape(-1, shape)[:self.n_own] if shape > 1 else f.x.array[:self.n_own]
        parts = self.comm.gather(np.array(vals), root=0)
        ids = self.comm.gather(self.own_ids, root=0)
        if self.comm.rank != 0:
            return None
        dense = np.zeros((self.n_global, shape) if shape > 1 else self.n_global)
        dense[np.concatenate(ids)] = np.concatenate(parts) if shape == 1 else np.vstack(parts)
        return dense[self.used]

    def gather_cells(self, values: np.ndarray) -> np.ndarray | None:
        """Per-cell values of the owned cells, in the order of :attr:`topology` (collective)."""
        parts = self.comm.gather(np.asarray(values, dtype=float), root=0)
        return np.concatenate(parts) if self.comm.rank == 0 else None


class FieldRecorder:
    """Records the fields of :mod:`lmee_hpc.physics.fields` at each state (collective).

    Args:
        ms: the meshed scene.
        es: the :class:`~lmee_hpc.physics.electrostatics.Electrostatics` of the run (its
            potential and, with mechanics, its submesh copy of the displacement).
        mech: the :class:`~lmee_hpc.physics.mechanics.Mechanics`, or None when λ_max = 1 (then
            only the liquid metal is written, undeformed).
    """

    def __init__(self, ms, es, mech=None):
        self.ms, self.es, self.mech = ms, es, mech
        self.comm = ms.mesh.comm
        self.lambdas: list[float] = []
        pts, wts = _quadrature(MEAN_DEGREE)
        self._weights = wts
        sub = es.submesh
        n_sub = sub.topology.index_map(sub.topology.dim).size_local
        self.lm = _Part("lm", sub, np.arange(n_sub, dtype=np.int32))
        self._lm_u1 = fem.Function(self.lm.V1)
        self._lm_phi1 = fem.Function(self.lm.S1)
        self._lm_p1 = fem.Function(self.lm.S1)
        grad_phi = ufl.grad(es.phi)
        if mech is not None:
            F = deformation_gradient(es.u_sub)
            flux = ufl.inv(F).T * grad_phi
            self._lm_det = compat.expression(ufl.det(F), pts)
        else:
            flux = grad_phi
            self._lm_det = None
        self._lm_j = compat.expression(ufl.sqrt(ufl.inner(flux, flux)), pts)
        self.elastomer = None
        if mech is not None:
            mesh = ms.mesh
            n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
            el_all = ms.cell_tags.find(T.ELASTOMER)  # owned and ghost cells
            self.elastomer = _Part("elastomer", mesh, el_all[el_all < n_cells])
            self._V0, to_w = mech.W.sub(0).collapse()
            self._to_w = np.asarray(to_w)
            self._u2 = fem.Function(self._V0)
            self._el_u1 = fem.Function(self.elastomer.V1)
            self._el_p1 = fem.Function(self.elastomer.S1)
            self._el_det = compat.expression(ufl.det(deformation_gradient(self._u2)), pts)
            # cell-by-cell copies of P1 pressures from the mixed space (same element and cell
            # vertex order: the k-th dof of a cell is the k-th pressure dof of that cell), over
            # owned and ghost cells so that every dof a process holds gets its value
            s1_el = compat.dofmap_array(self.elastomer.S1.dofmap)
            w_p = compat.dofmap_array(mech.W.sub(1).dofmap)
            self._el_p_map = (s1_el[el_all].ravel(), w_p[el_all].ravel())
            parent = np.asarray(es.parent_cells, dtype=np.int64)
            s1_lm = compat.dofmap_array(self.lm.S1.dofmap)[:len(parent)].reshape(-1, 4)
            if mech.model == "soft_solid":
                w_pl = compat.dofmap_array(mech.W.sub(2).dofmap)
                self._lm_p_map = (s1_lm.ravel(), w_pl[parent].reshape(-1, 4).ravel())
            else:
                cluster_of = {t: c for c, t in enumerate(ms.lm_clusters)}
                tag_of = np.zeros(mesh.topology.index_map(3).size_local
                                  + mesh.topology.index_map(3).num_ghosts, dtype=np.int64)
                tag_of[ms.cell_tags.indices] = ms.cell_tags.values
                self._lm_cluster = (s1_lm, np.array([cluster_of.get(int(t), 0)
                                                     for t in tag_of[parent]], dtype=np.int64))

    def record(self, lam: float) -> None:
        """Gather the fields of the current state (after the electrostatic solve at ``lam``)."""
        es, mech = self.es, self.mech
        self.lambdas.append(float(lam))
        lm = self.lm
        self._lm_phi1.interpolate(es.phi)
        step = {"potential": lm.gather_point(self._lm_phi1, 1)}
        step["current_density"] = lm.gather_cells(
            _cell_mean(self._lm_j, lm.mesh, lm.cells, self._weights))
        if mech is not None:
            self._lm_u1.interpolate(es.u_sub)
            step["displacement"] = lm.gather_point(self._lm_u1, 3)
            if mech.model == "soft_solid":
                dst, src = self._lm_p_map
                self._lm_p1.x.array[dst] = mech.w.x.array[src]
            else:
                dofs, cluster = self._lm_cluster
                self._lm_p1.x.array[dofs] = np.asarray(mech.P)[cluster][:, None]
            self._lm_p1.x.scatter_forward()
            step["pressure"] = lm.gather_point(self._lm_p1, 1)
            step["det_F"] = lm.gather_cells(
                _cell_mean(self._lm_det, lm.mesh, lm.cells, self._weights))
            el = self.elastomer
            self._u2.x.array[:] = mech.w.x.array[self._to_w]
            self._u2.x.scatter_forward()
            self._el_u1.interpolate(self._u2)
            dst, src = self._el_p_map
            self._el_p1.x.array[dst] = mech.w.x.array[src]
            self._el_p1.x.scatter_forward()
            el.steps.append({
                "displacement": el.gather_point(self._el_u1, 3),
                "pressure": el.gather_point(self._el_p1, 1),
                "det_F": el.gather_cells(
                    _cell_mean(self._el_det, el.mesh, el.cells, self._weights))})
        lm.steps.append(step)

    def fields(self) -> dict:
        """The recorded arrays as nested dicts (rank 0; empty elsewhere): ``lambda`` and, per
        part, ``geometry`` (N × 3), ``topology`` (M × 4, tetrahedra) and ``steps/<i>/<name>``."""
        if self.comm.rank != 0:
            return {}
        out = {"format": FIELDS_FORMAT, "lambda": np.asarray(self.lambdas),
               "mirror": ",".join(self.ms.mirror)}
        for part in (self.lm, self.elastomer):
            if part is None:
                continue
            out[part.name] = {"geometry": part.geometry, "topology": part.topology,
                              "steps": {str(i): s for i, s in enumerate(part.steps)}}
        return out


def _quadrature(degree: int) -> tuple[np.ndarray, np.ndarray]:
    import basix
    pts, wts = basix.make_quadrature(basix.CellType.tetrahedron, degree)
    return np.asarray(pts), np.asarray(wts)

"""XDMF files for ParaView from the fields stored in a run's HDF5 file.

A run with ``outputs.fields: true`` keeps its fields in ``/fields`` of its HDF5 file
(:mod:`lmee_hpc.physics.fields` says what they are): per part (``lm``, ``elastomer``) a
tetrahedral mesh, ``geometry`` (N × 3, reference configuration, in R) and ``topology`` (M × 4),
and per recorded state ``steps/<i>/<name>``, point data (N values or N × 3) or cell data (M
values); ``/fields/lambda`` holds the stretch of each state. The XDMF 3 files written here are
small XML descriptions of those arrays, one per part, ``<run_id>.<part>.xdmf``: a temporal
collection whose time is λ, every state a grid with all its fields. The heavy data stay in the
HDF5 file, referenced by its name relative to the XDMF file, so the two must sit in one folder
(:func:`export_fields` copies the arrays when it writes elsewhere). ParaView, VisIt and meshio
read them; the deformed body is "Warp By Vector" with ``displacement`` (scale 1), and mirror
planes listed in the file's ``mirror`` attribute unfold with "Reflect".

No DOLFINx here (h5py and the standard library only): export works on a login node. Every file
is written to a temporary name and renamed, so it is complete or absent.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import escape

PARTS = ("lm", "elastomer")
#: Fields given per cell (means over the cell); every other field is given at the vertices.
CELL_FIELDS = ("current_density", "det_F")


class FieldsMissing(LookupError):
    """The run's HDF5 file holds no fields in the layout this release writes."""


def _item(h5name: str, path: str, shape: tuple[int, ...], dtype) -> str:
    kind = "Int" if dtype.kind in "iu" else "Float"
    dims = " ".join(str(d) for d in shape)
    return (f'<DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{dtype.itemsize}" '
            f'Format="HDF">{escape(h5name)}:{escape(path)}</DataItem>')


def xdmf_text(h5file, part: str, h5name: str) -> str:
    """The XDMF document of ``part`` for an open h5py file whose ``/fields`` it describes."""
    g = h5file["fields"]
    lambdas = g["lambda"][()]
    p = g[part]
    geo, topo = p["geometry"], p["topology"]
    n_nodes, n_cells = geo.shape[0], topo.shape[0]
    mesh = (f'<Topology TopologyType="Tetrahedron" NumberOfElements="{n_cells}" '
            f'NodesPerElement="4">'
            f'{_item(h5name, topo.name, topo.shape, topo.dtype)}</Topology>'
            f'<Geometry GeometryType="XYZ">{_item(h5name, geo.name, geo.shape, geo.dtype)}'
            f'</Geometry>')
    grids = []
    for i, lam in enumerate(lambdas):
        step = p["steps"][str(i)]
        attrs = []
        for name in sorted(step):
            d = step[name]
            center = "Cell" if name in CELL_FIELDS else "Node"
            if d.shape[0] != (n_cells if center == "Cell" else n_nodes):
                raise ValueError(f"{d.name}: {d.shape[0]} values for {n_cells} cells and "
                                 f"{n_nodes} vertices")
            kind = "Vector" if d.ndim == 2 and d.shape[1] == 3 else "Scalar"
            attrs.append(f'<Attribute Name="{escape(name)}" AttributeType="{kind}" '
                         f'Center="{center}">{_item(h5name, d.name, d.shape, d.dtype)}'
                         f'</Attribute>')
        grids.append(f'<Grid Name="{part}_{i}" GridType="Uniform">{mesh}'
                     f'<Time Value="{float(lam)!r}"/>{"".join(attrs)}</Grid>')
    mirror = g.attrs.get("mirror", "")
    mirror = mirror.decode() if isinstance(mirror, bytes) else str(mirror)
    info = (f'<Information Name="lmee_hpc" Value="part {part}; time = stretch λ; lengths in R, '
            f'pressure in μ (positive in compression), potential in V, current_density |j| in '
            f'σV/R; mirror planes: {mirror or "none"}"/>')
    return ('<?xml version="1.0"?>\n<Xdmf Version="3.0">\n<Domain>\n' + info + "\n"
            f'<Grid Name="{part}" GridType="Collection" CollectionType="Temporal">\n'
            + "\n".join(grids) + "\n</Grid>\n</Domain>\n</Xdmf>\n")


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def has_fields(h5path: Path) -> bool:
    """Whether the HDF5 file holds fields in the layout of :mod:`lmee_hpc.physics.fields`."""
    import h5py

    with h5py.File(h5path, "r") as f:
        return "fields" in f and "lambda" in f["fields"] and any(p in f["fields"] for p in PARTS)


def write_xdmf(h5path: Path, run_id: str | None = None) -> list[Path]:
    """Write ``<run_id>.<part>.xdmf`` beside ``h5path`` for each part it holds; the paths.

    Raises:
        FieldsMissing: the file has no fields of this layout (``outputs.fields`` was false, or
            the run was made by a release that stored point clouds only).
    """
    import h5py

    h5path = Path(h5path)
    run_id = run_id or h5path.stem
    written = []
    with h5py.File(h5path, "r") as f:
        if "fields" not in f or "lambda" not in f["fields"]:
            raise FieldsMissing(f"{h5path.name} holds no fields for ParaView (the run did not ask "
                                "for outputs.fields, or was stored by an older release)")
        texts = {part: xdmf_text(f, part, h5path.name) for part in PARTS if part in f["fields"]}
    for part, text in texts.items():
        target = h5path.with_name(f"{run_id}.{part}.xdmf")
        _atomic_write(target, text)
        written.append(target)
    return written


def export_fields(h5path: Path, out_dir: Path, run_id: str | None = None) -> list[Path]:
    """XDMF files of a stored run in ``out_dir``: beside the run's HDF5 file they reference it;
    elsewhere the ``/fields`` group is first copied to ``out_dir/<run_id>.fields.h5`` (atomically),
    so the folder is self-contained. Returns the files written."""
    import h5py

    h5path, out_dir = Path(h5path), Path(out_dir)
    run_id = run_id or h5path.stem
    out_dir.mkdir(parents=True, exist_ok=True)
    if out_dir.resolve() == h5path.parent.resolve():
        return write_xdmf(h5path, run_id)
    if not has_fields(h5path):
        raise FieldsMissing(f"{h5path.name} holds no fields for ParaView (the run did not ask "
                            "for outputs.fields, or was stored by an older release)")
    target = out_dir / f"{run_id}.fields.h5"
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        with h5py.File(h5path, "r") as src, h5py.File(tmp, "w") as dst:
            src.copy(src["fields"], dst, name="fields")
            for k, v in src.attrs.items():
                dst.attrs[k] = v
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()
    return [target, *write_xdmf(target, run_id)]

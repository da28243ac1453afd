"""One HDF5 file per run for arrays (per-step vectors, neck radii, fields when asked).

Files live at ``<root>/<run_id[:2]>/<run_id>.h5`` (``root`` is the job's ``output_dir`` or the
results root) and are written to a temporary name in the same folder, then renamed, so a reader
never sees half a file. h5py is imported only here, inside the functions.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ..result import RunResult

_STEP_FIELDS = ("lam", "omega", "dR", "stress", "stress_dimless", "min_det_f",
                "lm_volume_change", "newton_iterations", "cutbacks", "electro_iterations",
                "krylov_iterations", "omega_upper")


def arrays_path(root: Path, run_id: str) -> Path:
    """Where the HDF5 file of ``run_id`` goes under ``root``."""
    return Path(root) / run_id[:2] / f"{run_id}.h5"


def _put(group, name: str, value: Any) -> None:
    import numpy as np

    if isinstance(value, dict):
        sub = group.create_group(name)
        for k, v in value.items():
            _put(sub, str(k), v)
    elif value is None:
        return
    elif isinstance(value, str):
        group.attrs[name] = value
    else:
        arr = np.asarray(value)
        if arr.dtype == object:
            arr = np.asarray([str(v) for v in np.ravel(arr)], dtype="S")
        group.create_dataset(name, data=arr, compression="gzip" if arr.size > 1024 else None)


def write_arrays(path: Path, run_id: str, result: "RunResult") -> Path:
    """Write the run's arrays to ``path`` atomically (temporary name, then ``os.replace``).

    Contents: ``/steps/<field>`` (one value per accepted step; ``omega_upper``, the dual bound
    of Ω, is NaN unless the run asked for it), ``/steps/lm_pressure`` and
    ``/steps/lm_pressure_spread`` (steps × clusters, NaN-padded), ``/neck_radii`` (in R), and
    ``/fields/...`` when the run produced fields (only if ``outputs.fields``; the layout is
    described in :mod:`lmee_hpc.store.xdmf`, which writes the XDMF files that view them).
    """
    import h5py
    import numpy as np

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["run_id"] = run_id
            f.attrs["family"] = result.family
            steps = f.create_group("steps")
            for name in _STEP_FIELDS:
                steps.create_dataset(name, data=np.asarray([getattr(s, name) for s in result.steps],
                                                           dtype=float))
            for name in ("lm_pressure", "lm_pressure_spread"):
                rows = [list(getattr(s, name)) for s in result.steps]
                width = max((len(r) for r in rows), default=0)
                arr = np.full((len(rows), width), np.nan)
                for i, r in enumerate(rows):
                    arr[i, :len(r)] = r
                steps.create_dataset(name, data=arr)
            f.create_dataset("neck_radii", data=np.asarray(result.neck_radii, dtype=float))
            if result.fields:
                _put(f, "fields", result.fields)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_arrays(path: Path) -> dict[str, Any]:
    """Read a run's HDF5 file into nested dicts of NumPy arrays."""
    import h5py

    def walk(g):
        return {k: (walk(v) if isinstance(v, h5py.Group) else v[()]) for k, v in g.items()}

    with h5py.File(path, "r") as f:
        out = walk(f)
        out["attrs"] = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    return out

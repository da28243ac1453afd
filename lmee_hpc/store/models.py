"""SQL tables of the job service (SQLAlchemy 2.0 typed models).

Times are Unix epoch seconds (float, UTC) taken from the clock of the process that writes them;
leases compare against the claiming worker's clock, so worker hosts need synchronised clocks (NTP).
Resistances are in ohm, stresses in Pa, lengths in m unless a column name says otherwise.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import JSON, Boolean, Float, ForeignKey, Index, Integer, String, Text
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

#: ``lmee_meta.schema_version`` of every database from revision 0002 on: 3 means "the Alembic
#: revision in ``alembic_version`` decides" (lmee_hpc.store.migrate). Never bump it again: a change
#: of a table is a new revision (docs/developer-migrations.md). It stays in ``lmee_meta`` so that
#: the lmee releases before migrations (schema version 2) refuse such a database as newer.
SCHEMA_VERSION = 3

#: Run states.
QUEUED, RUNNING, DONE, FAILED, CANCELLED = "QUEUED", "RUNNING", "DONE", "FAILED", "CANCELLED"
STATES = (QUEUED, RUNNING, DONE, FAILED, CANCELLED)
FINAL_STATES = (DONE, FAILED, CANCELLED)


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON}


class Meta(Base):
    """Key/value facts about the database itself (``schema_version``)."""

    __tablename__ = "lmee_meta"
    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    value: Mapped[str] = mapped_column(String(200))


class Job(Base):
    """One submitted job file; its runs are linked through :class:`JobRun`."""

    __tablename__ = "jobs"
    job_id: Mapped[str] = mapped_column(String(64), primary_key=True)
    name: Mapped[str] = mapped_column(String(100), index=True)
    family: Mapped[str] = mapped_column(String(32))
    spec: Mapped[dict[str, Any]] = mapped_column(JSON)
    source: Mapped[str | None] = mapped_column(Text)
    output_dir: Mapped[str | None] = mapped_column(Text)
    swept: Mapped[list[Any]] = mapped_column(JSON)         # names of the varied parameters
    param_keys: Mapped[list[Any]] = mapped_column(JSON)    # every key of the runs' params
    n_runs: Mapped[int] = mapped_column(Integer)
    max_attempts: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[float] = mapped_column(Float)


class Run(Base):
    """One scene to solve, identified by the hash of its canonical spec."""

    __tablename__ = "runs"
    run_id: Mapped[str] = mapped_column(String(64), primary_key=True)
    seq: Mapped[int] = mapped_column(Integer, index=True)  # claim order (submission order)
    job_id: Mapped[str] = mapped_column(ForeignKey("jobs.job_id"))  # first job that asked for it
    family: Mapped[str] = mapped_column(String(32), index=True)
    scene: Mapped[str] = mapped_column(Text)                # canonical scene JSON
    result_format: Mapped[int] = mapped_column(Integer)     # RESULT_FORMAT_VERSION of run_id
    params: Mapped[dict[str, Any]] = mapped_column(JSON)
    output_dir: Mapped[str | None] = mapped_column(Text)
    state: Mapped[str] = mapped_column(String(16), default=QUEUED)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    worker: Mapped[str | None] = mapped_column(String(200))
    slurm_job: Mapped[str | None] = mapped_column(String(40))  # SLURM_JOB_ID of that worker
    claim_token: Mapped[str | None] = mapped_column(String(32))
    lease_expires_at: Mapped[float | None] = mapped_column(Float)
    created_at: Mapped[float] = mapped_column(Float)
    claimed_at: Mapped[float | None] = mapped_column(Float)
    heartbeat_at: Mapped[float | None] = mapped_column(Float)
    finished_at: Mapped[float | None] = mapped_column(Float)
    progress_step: Mapped[int | None] = mapped_column(Integer)
    progress_steps: Mapped[int | None] = mapped_column(Integer)
    progress_lambda: Mapped[float | None] = mapped_column(Float)
    failure_class: Mapped[str | None] = mapped_column(String(40))
    failure_message: Mapped[str | None] = mapped_column(Text)
    log_path: Mapped[str | None] = mapped_column(Text)

    __table_args__ = (Index("ix_runs_state_seq", "state", "seq"),
                      Index("ix_runs_state_lease", "state", "lease_expires_at"),
                      Index("ix_runs_state_slurm", "state", "slurm_job"))


class JobRun(Base):
    """Membership of a run in a job, with the run's parameters as that job names them."""

    __tablename__ = "job_runs"
    job_id: Mapped[str] = mapped_column(ForeignKey("jobs.job_id", ondelete="CASCADE"),
                                        primary_key=True)
    run_id: Mapped[str] = mapped_column(ForeignKey("runs.run_id", ondelete="CASCADE"),
                                        primary_key=True)
    position: Mapped[int] = mapped_column(Integer)
    params: Mapped[dict[str, Any]] = mapped_column(JSON)

    __table_args__ = (Index("ix_job_runs_run", "run_id"),)


class Result(Base):
    """Scalar outputs of a finished run (Ω0, G, γ, γ_path, τ, ΔΩ/Ω0 at λ_max, error, dofs,
    times)."""

    __tablename__ = "results"
    run_id: Mapped[str] = mapped_column(ForeignKey("runs.run_id", ondelete="CASCADE"),
                                        primary_key=True)
    omega0: Mapped[float | None] = mapped_column(Float)           # Ω at λ = 1, ohm
    omega0_dimless: Mapped[float | None] = mapped_column(Float)   # Ω0·σ·R
    gauge_factor: Mapped[float | None] = mapped_column(Float, index=True)
    gauge_fit: Mapped[str | None] = mapped_column(String(200))
    gamma: Mapped[float | None] = mapped_column(Float, index=True)  # the family's γ
    gamma_path: Mapped[float | None] = mapped_column(Float)
    tortuosity: Mapped[float | None] = mapped_column(Float)
    n_necks: Mapped[int | None] = mapped_column(Integer)
    n_droplets: Mapped[int | None] = mapped_column(Integer)
    lambda_max: Mapped[float | None] = mapped_column(Float)
    dR_at_lambda_max: Mapped[float | None] = mapped_column(Float)
    secant_at_lambda_max: Mapped[float | None] = mapped_column(Float)
    error_estimate: Mapped[float | None] = mapped_column(Float)
    error_method: Mapped[str | None] = mapped_column(String(40))
    dofs: Mapped[int | None] = mapped_column(Integer)             # total over all fields
    cells: Mapped[int | None] = mapped_column(Integer)
    h: Mapped[float | None] = mapped_column(Float)                # element size at LM, in R
    radius: Mapped[float | None] = mapped_column(Float)           # R, m
    mu: Mapped[float | None] = mapped_column(Float)               # Pa
    length: Mapped[float | None] = mapped_column(Float)           # L, m
    ranks: Mapped[int | None] = mapped_column(Integer)
    memory_peak_mb: Mapped[float | None] = mapped_column(Float)
    percolates: Mapped[bool | None] = mapped_column(Boolean)
    wall_time_s: Mapped[float | None] = mapped_column(Float)
    timings: Mapped[dict[str, Any]] = mapped_column(JSON)         # s per stage
    record: Mapped[dict[str, Any]] = mapped_column(JSON)          # the rest of RunResult
    arrays_path: Mapped[str | None] = mapped_column(Text)         # HDF5 file of this run
    stored_at: Mapped[float] = mapped_column(Float)


class CurvePoint(Base):
    """One accepted load step of a run."""

    __tablename__ = "curve_points"
    run_id: Mapped[str] = mapped_column(ForeignKey("runs.run_id", ondelete="CASCADE"),
                                        primary_key=True)
    step: Mapped[int] = mapped_column(Integer, primary_key=True)  # 0: reference state λ = 1
    lam: Mapped[float] = mapped_column(Float)
    omega: Mapped[float | None] = mapped_column(Float)            # ohm
    dR: Mapped[float | None] = mapped_column(Float)               # ΔΩ/Ω0
    stress: Mapped[float | None] = mapped_column(Float)           # nominal P_xx, Pa
    stress_dimless: Mapped[float | None] = mapped_column(Float)   # P_xx / μ
    min_det_f: Mapped[float | None] = mapped_column(Float)
    lm_volume_change: Mapped[float | None] = mapped_column(Float)
    newton_iterations: Mapped[int | None] = mapped_column(Integer)
    cutbacks: Mapped[int | None] = mapped_column(Integer)
    electro_iterations: Mapped[int | None] = mapped_column(Integer)


class LinkLawRecord(Base):
    """A link law of the network model (:mod:`lmee_hpc.network.law`), fitted from the results
    of a calibration job (``lmee network fit``). ``law_id`` is the content hash of ``law``, the
    name a spec gives in ``solver.link_law``. Added by revision 0003."""

    __tablename__ = "link_laws"
    law_id: Mapped[str] = mapped_column(String(40), primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))                 # "table" | "form"
    job_id: Mapped[str | None] = mapped_column(String(64), index=True)  # the calibration job
    code_version: Mapped[str] = mapped_column(String(40))
    n_points: Mapped[int] = mapped_column(Integer)                # calibration points used
    n_held_back: Mapped[int] = mapped_column(Integer)
    fit_rms: Mapped[float | None] = mapped_column(Float)          # relative, over calibration
    fit_max: Mapped[float | None] = mapped_column(Float)
    held_back_rms: Mapped[float | None] = mapped_column(Float)    # relative, held-back points
    held_back_max: Mapped[float | None] = mapped_column(Float)
    law: Mapped[dict[str, Any]] = mapped_column(JSON)             # LinkLaw.to_dict()
    created_at: Mapped[float] = mapped_column(Float)


class LawValidationRecord(Base):
    """A link law's measured discrepancy from the finite elements on one family of scenes
    (``lmee network validate``): the network model run on the scenes of finished
    finite-element runs, compared run by run. A network run with that law on a scene of that
    family takes its error estimate from the newest such row
    (:func:`lmee_hpc.network.validate.model_error`). ``validation_id`` is the content hash of
    ``stats`` and the compared runs. Added by revision 0004."""

    __tablename__ = "law_validations"
    validation_id: Mapped[str] = mapped_column(String(40), primary_key=True)
    law_id: Mapped[str] = mapped_column(String(40), index=True)   # "affine" or a link_laws id
    family: Mapped[str] = mapped_column(String(32))
    n_runs: Mapped[int] = mapped_column(Integer)                  # finite-element runs compared
    jobs: Mapped[list[str]] = mapped_column(JSON)                 # their job ids
    code_version: Mapped[str] = mapped_column(String(40))
    stats: Mapped[dict[str, Any]] = mapped_column(JSON)           # validate.summarise()
    created_at: Mapped[float] = mapped_column(Float)

"""Baseline: the tables of schema version 2 (the last layout before migrations).

A database made by that lmee has these tables, ``lmee_meta.schema_version`` = 2 and no
``alembic_version``; ``lmee db upgrade`` stamps it at this revision and goes on from here.
Run on an empty database (tests, ``python -m lmee_hpc.store.migrate revision``), it creates them.
"""

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "jobs",
        sa.Column("job_id", sa.String(length=64), nullable=False),
        sa.Column("name", sa.String(length=100), nullable=False),
        sa.Column("family", sa.String(length=32), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=False),
        sa.Column("source", sa.Text(), nullable=True),
        sa.Column("output_dir", sa.Text(), nullable=True),
        sa.Column("swept", sa.JSON(), nullable=False),
        sa.Column("param_keys", sa.JSON(), nullable=False),
        sa.Column("n_runs", sa.Integer(), nullable=False),
        sa.Column("max_attempts", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("job_id"))
    op.create_index("ix_jobs_name", "jobs", ["name"])

    meta = op.create_table(
        "lmee_meta",
        sa.Column("key", sa.String(length=64), nullable=False),
        sa.Column("value", sa.String(length=200), nullable=False),
        sa.PrimaryKeyConstraint("key"))
    op.bulk_insert(meta, [{"key": "schema_version", "value": "2"}])

    op.create_table(
        "runs",
        sa.Column("run_id", sa.String(length=64), nullable=False),
        sa.Column("seq", sa.Integer(), nullable=False),
        sa.Column("job_id", sa.String(length=64), nullable=False),
        sa.Column("family", sa.String(length=32), nullable=False),
        sa.Column("scene", sa.Text(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("output_dir", sa.Text(), nullable=True),
        sa.Column("state", sa.String(length=16), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("max_attempts", sa.Integer(), nullable=False),
        sa.Column("worker", sa.String(length=200), nullable=True),
        sa.Column("slurm_job", sa.String(length=40), nullable=True),
        sa.Column("claim_token", sa.String(length=32), nullable=True),
        sa.Column("lease_expires_at", sa.Float(), nullable=True),
        sa.Column("created_at", sa.Float(), nullable=False),
        sa.Column("claimed_at", sa.Float(), nullable=True),
        sa.Column("heartbeat_at", sa.Float(), nullable=True),
        sa.Column("finished_at", sa.Float(), nullable=True),
        sa.Column("progress_step", sa.Integer(), nullable=True),
        sa.Column("progress_steps", sa.Integer(), nullable=True),
        sa.Column("progress_lambda", sa.Float(), nullable=True),
        sa.Column("failure_class", sa.String(length=40), nullable=True),
        sa.Column("failure_message", sa.Text(), nullable=True),
        sa.Column("log_path", sa.Text(), nullable=True),
        sa.ForeignKeyConstraint(["job_id"], ["jobs.job_id"]),
        sa.PrimaryKeyConstraint("run_id"))
    op.create_index("ix_runs_family", "runs", ["family"])
    op.create_index("ix_runs_seq", "runs", ["seq"])
    op.create_index("ix_runs_state_lease", "runs", ["state", "lease_expires_at"])
    op.create_index("ix_runs_state_seq", "runs", ["state", "seq"])
    op.create_index("ix_runs_state_slurm", "runs", ["state", "slurm_job"])

    op.create_table(
        "curve_points",
        sa.Column("run_id", sa.String(length=64), nullable=False),
        sa.Column("step", sa.Integer(), nullable=False),
        sa.Column("lam", sa.Float(), nullable=False),
        sa.Column("omega", sa.Float(), nullable=True),
        sa.Column("dR", sa.Float(), nullable=True),
        sa.Column("stress", sa.Float(), nullable=True),
        sa.Column("stress_dimless", sa.Float(), nullable=True),
        sa.Column("min_det_f", sa.Float(), nullable=True),
        sa.Column("lm_volume_change", sa.Float(), nullable=True),
        sa.Column("newton_iterations", sa.Integer(), nullable=True),
        sa.Column("cutbacks", sa.Integer(), nullable=True),
        sa.Column("electro_iterations", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(["run_id"], ["runs.run_id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("run_id", "step"))

    op.create_table(
        "job_runs",
        sa.Column("job_id", sa.String(length=64), nullable=False),
        sa.Column("run_id", sa.String(length=64), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.ForeignKeyConstraint(["job_id"], ["jobs.job_id"], ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["run_id"], ["runs.run_id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("job_id", "run_id"))
    op.create_index("ix_job_runs_run", "job_runs", ["run_id"])

    op.create_table(
        "results",
        sa.Column("run_id", sa.String(length=64), nullable=False),
        sa.Column("omega0", sa.Float(), nullable=True),
        sa.Column("omega0_dimless", sa.Float(), nullable=True),
        sa.Column("gauge_factor", sa.Float(), nullable=True),
        sa.Column("gauge_fit", sa.String(length=200), nullable=True),
        sa.Column("gamma", sa.Float(), nullable=True),
        sa.Column("gamma_path", sa.Float(), nullable=True),
        sa.Column("tortuosity", sa.Float(), nullable=True),
        sa.Column("n_necks", sa.Integer(), nullable=True),
        sa.Column("n_droplets", sa.Integer(), nullable=True),
        sa.Column("lambda_max", sa.Float(), nullable=True),
        sa.Column("dR_at_lambda_max", sa.Float(), nullable=True),
        sa.Column("secant_at_lambda_max", sa.Float(), nullable=True),
        sa.Column("error_estimate", sa.Float(), nullable=True),
        sa.Column("error_method", sa.String(length=40), nullable=True),
        sa.Column("dofs", sa.Integer(), nullable=True),
        sa.Column("cells", sa.Integer(), nullable=True),
        sa.Column("h", sa.Float(), nullable=True),
        sa.Column("radius", sa.Float(), nullable=True),
        sa.Column("mu", sa.Float(), nullable=True),
        sa.Column("length", sa.Float(), nullable=True),
        sa.Column("ranks", sa.Integer(), nullable=True),
        sa.Column("memory_peak_mb", sa.Float(), nullable=True),
        sa.Column("percolates", sa.Boolean(), nullable=True),
        sa.Column("wall_time_s", sa.Float(), nullable=True),
        sa.Column("timings", sa.JSON(), nullable=False),
        sa.Column("record", sa.JSON(), nullable=False),
        sa.Column("arrays_path", sa.Text(), nullable=True),
        sa.Column("stored_at", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(["run_id"], ["runs.run_id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("run_id"))
    op.create_index("ix_results_gamma", "results", ["gamma"])
    op.create_index("ix_results_gauge_factor", "results", ["gauge_factor"])


def downgrade() -> None:
    for table in ("results", "job_runs", "curve_points", "runs", "lmee_meta", "jobs"):
        op.drop_table(table)

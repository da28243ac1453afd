"""Link laws of the network model (table ``link_laws``).

A new table (``lmee_hpc.store.models.LinkLawRecord``): one row per link law fitted by
``lmee network fit`` from a calibration job, keyed by its content hash (what a spec names in
``solver.link_law``), with its kind, calibration job, code version, fit errors and the law itself
as JSON. Existing tables are not touched.
"""

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "link_laws",
        sa.Column("law_id", sa.String(length=40), nullable=False),
        sa.Column("kind", sa.String(length=16), nullable=False),
        sa.Column("job_id", sa.String(length=64), nullable=True),
        sa.Column("code_version", sa.String(length=40), nullable=False),
        sa.Column("n_points", sa.Integer(), nullable=False),
        sa.Column("n_held_back", sa.Integer(), nullable=False),
        sa.Column("fit_rms", sa.Float(), nullable=True),
        sa.Column("fit_max", sa.Float(), nullable=True),
        sa.Column("held_back_rms", sa.Float(), nullable=True),
        sa.Column("held_back_max", sa.Float(), nullable=True),
        sa.Column("law", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("law_id"),
    )
    with op.batch_alter_table("link_laws") as batch:
        batch.create_index(batch.f("ix_link_laws_job_id"), ["job_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("link_laws") as batch:
        batch.drop_index(batch.f("ix_link_laws_job_id"))
    op.drop_table("link_laws")

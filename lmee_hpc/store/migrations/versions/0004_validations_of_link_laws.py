"""Validations of link laws against the finite elements (table ``law_validations``).

A new table (``lmee_hpc.store.models.LawValidationRecord``): one row per comparison of a link law
of the network model with finished finite-element runs of one family of scenes (``lmee network
validate``), keyed by a content hash, with the law, the family, the compared jobs, the code
version and the measured discrepancies as JSON. Existing tables are not touched.
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "law_validations",
        sa.Column("validation_id", sa.String(length=40), nullable=False),
        sa.Column("law_id", sa.String(length=40), nullable=False),
        sa.Column("family", sa.String(length=32), nullable=False),
        sa.Column("n_runs", sa.Integer(), nullable=False),
        sa.Column("jobs", sa.JSON(), nullable=False),
        sa.Column("code_version", sa.String(length=40), nullable=False),
        sa.Column("stats", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("validation_id"),
    )
    with op.batch_alter_table("law_validations") as batch:
        batch.create_index(batch.f("ix_law_validations_law_id"), ["law_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("law_validations") as batch:
        batch.drop_index(batch.f("ix_law_validations_law_id"))
    op.drop_table("law_validations")

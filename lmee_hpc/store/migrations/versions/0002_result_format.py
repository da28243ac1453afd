"""Runs record the result format they were made with (``runs.result_format``).

A run's id hashes its scene with :data:`lmee_hpc.RESULT_FORMAT_VERSION`; the column says which
format that was, so runs of an older format stay queryable beside new ones
(``lmee query --where "result_format == 1"``). Every run before this revision is format 1.
``lmee_meta.schema_version`` becomes 3, which the lmee releases before migrations refuse as newer.
"""

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # Fill the existing rows through a server default, then drop it: new rows must say their
    # format. (SQLite rebuilds the table for the second step: batch mode.)
    with op.batch_alter_table("runs") as batch:
        batch.add_column(sa.Column("result_format", sa.Integer(), nullable=False,
                                   server_default=sa.text("1")))
    with op.batch_alter_table("runs") as batch:
        batch.alter_column("result_format", existing_type=sa.Integer(), existing_nullable=False,
                           server_default=None)
    op.execute("UPDATE lmee_meta SET value = '3' WHERE key = 'schema_version'")


def downgrade() -> None:
    with op.batch_alter_table("runs") as batch:
        batch.drop_column("result_format")
    op.execute("UPDATE lmee_meta SET value = '2' WHERE key = 'schema_version'")

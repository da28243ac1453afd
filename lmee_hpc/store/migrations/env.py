"""Alembic environment of lmee: always online, on the connection that
:mod:`lmee_hpc.store.migrate` hands over (already inside its locked transaction)."""

from alembic import context

from lmee_hpc.store.models import Base

connection = context.config.attributes.get("connection")
if connection is None:
    raise RuntimeError("lmee migrations run through `lmee db upgrade` (or "
                       "`python -m lmee_hpc.store.migrate`), not the alembic command")

context.configure(connection=connection, target_metadata=Base.metadata,
                  render_as_batch=True,            # SQLite: ALTERs as copy-and-move
                  compare_type=True, transaction_per_migration=False)
with context.begin_transaction():
    context.run_migrations()

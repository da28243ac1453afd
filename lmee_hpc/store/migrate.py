"""Schema migrations (Alembic): which revision a database is at, and ``lmee db upgrade``.

Every change of the tables is an Alembic revision in ``lmee_hpc/store/migrations/versions/``
(``NNNN_slug.py``, one linear chain). A database records its revision in Alembic's
``alembic_version`` table. A new database is created from the models and stamped at the head
revision. A database of schema version 2 (the layout before migrations, recorded only in
``lmee_meta``) is at revision ``0001``.

Only ``lmee db upgrade`` (:func:`upgrade`) migrates. Every other command opens a database through
:func:`lmee_hpc.store.engine.open_store`, which refuses one that is not at the head revision
(:func:`state_of`, :func:`refusal`), so workers starting at once never race to change the tables.
Creating a new database and upgrading one both run in one transaction under the database's writer
lock (SQLite ``BEGIN IMMEDIATE``; a PostgreSQL transaction-level advisory lock) and look at the
revision again once they hold it. An upgrade on SQLite runs with foreign-key enforcement off (a
table rebuilt by Alembic's batch mode is dropped and renamed, and the drop must not cascade into
the tables that reference it) and checks the foreign keys before it commits.

Checking the revision and creating a new database need no Alembic import (the revisions are named
by their file names), so ``lmee status`` and a first ``lmee submit`` stay fast; Alembic is imported
to upgrade.

Developers: ``python -m lmee_hpc.store.migrate revision -m "what changed"`` writes the next
revision from the difference between the migrated schema and the models
(docs/developer-migrations.md).
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from sqlalchemy import (Column, Connection, Engine, MetaData, PrimaryKeyConstraint, String, Table,
                        insert, inspect, select, text)
from sqlalchemy.engine import make_url

from .engine import (SchemaMismatch, StoreError, database_errors, make_engine, mask_url,
                     resolve_url)
from .models import SCHEMA_VERSION, Base, Meta
from .queue import other_format_pending

MIGRATIONS = Path(__file__).resolve().with_name("migrations")
VERSION_TABLE = "alembic_version"
#: The revision of a database that has ``lmee_meta.schema_version`` 2 and no version table.
LEGACY_REVISION = "0001"
LEGACY_SCHEMA_VERSION = 2
#: Key of the PostgreSQL advisory lock held while the tables are created or migrated.
PG_LOCK_KEY = 0x6C6D6565  # "lmee"


def revisions() -> list[str]:
    """Revision ids, oldest first (from the file names ``NNNN_slug.py``; no Alembic import)."""
    names = sorted(p.name for p in (MIGRATIONS / "versions").glob("[0-9][0-9][0-9][0-9]_*.py"))
    return [n[:4] for n in names]


def head() -> str:
    """The newest revision: the layout of :mod:`lmee_hpc.store.models`."""
    return revisions()[-1]


@dataclass(frozen=True)
class DbState:
    """Where a database stands against this lmee.

    Attributes:
        status: ``empty`` (no tables), ``current`` (at head), ``older`` (an earlier revision:
            ``lmee db upgrade``), ``newer`` (a revision this lmee does not know), ``too_old``
            (schema version 0 or 1: cannot be upgraded), ``foreign`` (tables that are not lmee's).
        revision: the database's revision (``0001`` for a schema-2 database), if any.
        legacy: schema version 2 without a version table (stamped ``0001`` before upgrading).
        detail: what was found, for messages.
    """

    status: str
    revision: str | None = None
    legacy: bool = False
    detail: str = ""


def state_of(conn: Connection) -> DbState:
    """Read the revision of the database on ``conn`` (a table listing and one SELECT)."""
    tables = set(inspect(conn).get_table_names())
    if not tables:
        return DbState("empty")
    known = revisions()
    if VERSION_TABLE in tables:
        revs = list(conn.execute(text(f"SELECT version_num FROM {VERSION_TABLE}")).scalars())
        if len(revs) != 1:
            return DbState("newer", detail=f"revisions {revs!r}")
        rev = revs[0]
        if rev == known[-1]:
            return DbState("current", rev)
        return DbState("older" if rev in known else "newer", rev)
    if "lmee_meta" not in tables:
        return DbState("foreign", detail=", ".join(sorted(tables)[:5]))
    value = conn.execute(select(Meta.value).where(Meta.key == "schema_version")).scalar()
    if value is None or not value.isdigit():
        return DbState("foreign", detail=f"schema version {value!r}")
    if int(value) == LEGACY_SCHEMA_VERSION:
        return DbState("older", LEGACY_REVISION, legacy=True, detail="schema version 2")
    if int(value) < LEGACY_SCHEMA_VERSION:
        return DbState("too_old", detail=f"schema version {value}")
    return DbState("foreign", detail=f"schema version {value} but no {VERSION_TABLE} table")


def refusal(url: str, st: DbState) -> str:
    """The one-line reason why a database in state ``st`` cannot be used as it is."""
    where = mask_url(url)
    if st.status == "older":
        return (f"{where} was written by an older lmee_hpc (database revision {st.revision}, "
                f"this lmee_hpc needs {head()}): run `lmee db upgrade` with the same --db to "
                f"upgrade it in place (its runs and results are kept)")
    if st.status == "newer":
        rev = st.revision or st.detail
        return (f"{where} was written by a newer lmee_hpc (database revision {rev}, newest "
                f"known here {head()}): upgrade lmee_hpc to use it")
    if st.status == "too_old":
        return (f"{where} uses lmee {st.detail}, older than `lmee db upgrade` can convert "
                f"(schema version {LEGACY_SCHEMA_VERSION} and later): read it with the lmee "
                f"that wrote it, and use a new database (--db) for new work")
    if st.status == "foreign":
        return (f"{where} has tables but no lmee schema version ({st.detail}): it was written "
                f"by another program or an lmee older than schema version 1. Use a new "
                f"database (--db) or move this one aside")
    if st.status == "empty":
        return f"{where} holds no lmee database (submit a job first)"
    return f"{where} is at revision {st.revision}"


@contextmanager
def consistent(engine: Engine) -> Iterator[Connection]:
    """A connection whose statements all read one snapshot of the database.

    :func:`state_of` reads the table list and then ``lmee_meta``. Under PostgreSQL's default
    READ COMMITTED every statement sees the commits made before it, so an upgrade committing
    between the two reads looks like a database that is neither old nor new ("schema version 3
    but no alembic_version table"). REPEATABLE READ takes one snapshot for the transaction.
    SQLite needs nothing: its read transaction (``BEGIN DEFERRED``) is already one snapshot.
    """
    with engine.connect() as conn:
        if engine.dialect.name == "postgresql":
            conn = conn.execution_options(isolation_level="REPEATABLE READ")
        yield conn


def check(conn: Connection, url: str) -> DbState:
    """The database's state if it can be used as it is (``current`` or ``empty``).

    Raises:
        SchemaMismatch: any other state, with :func:`refusal`'s message.
    """
    st = state_of(conn)
    if st.status not in ("current", "empty"):
        raise SchemaMismatch(refusal(url, st))
    return st


# --------------------------------------------------------------------------------------------
# Locked transactions, creation, stamping

@contextmanager
def locked(engine: Engine, foreign_keys: bool = True) -> Iterator[Connection]:
    """One transaction that no other creator or migrator runs beside.

    SQLite: ``BEGIN IMMEDIATE`` (the database's single writer lock). PostgreSQL: a transaction
    holding the advisory lock :data:`PG_LOCK_KEY` (other transactions keep working; another
    creator or migrator waits). Committed on exit, rolled back on an exception.

    Args:
        foreign_keys: False turns SQLite's foreign-key enforcement off for this transaction (it
            can only be changed outside a transaction); it is turned back on afterwards.
    """
    with engine.connect() as conn:
        sqlite = engine.dialect.name == "sqlite"
        if sqlite and not foreign_keys:
            conn.connection.driver_connection.execute("PRAGMA foreign_keys=OFF")
        try:
            if sqlite:
                conn.execution_options(lmee_begin="IMMEDIATE")
            with conn.begin():
                if engine.dialect.name == "postgresql":
                    conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": PG_LOCK_KEY})
                yield conn
        finally:
            if sqlite and not foreign_keys:
                conn.connection.driver_connection.execute("PRAGMA foreign_keys=ON")


def _script():
    from alembic.script import ScriptDirectory

    return ScriptDirectory(str(MIGRATIONS))


def stamp(conn: Connection, revision: str) -> None:
    """Record ``revision`` in the version table without running migrations."""
    from alembic.migration import MigrationContext

    MigrationContext.configure(conn).stamp(_script(), revision)


#: Alembic's version table as Alembic itself creates it (``alembic.runtime.migration``), so
#: that a new database is stamped without importing Alembic (half a second on a login node).
_VERSION_TABLE = Table(VERSION_TABLE, MetaData(),
                       Column("version_num", String(32), nullable=False),
                       PrimaryKeyConstraint("version_num", name="alembic_version_pkc"))


def _stamp_new(conn: Connection, revision: str) -> None:
    _VERSION_TABLE.create(conn)
    conn.execute(_VERSION_TABLE.insert(), [{"version_num": revision}])


def create(engine: Engine, url: str) -> bool:
    """Create the tables of the models in an empty database, stamped at the head revision.

    Safe when several processes try at once: the first creates, the others find it done.

    Returns:
        True if this call created the tables.

    Raises:
        SchemaMismatch: meanwhile the database got tables of another revision.
    """
    with locked(engine) as conn:
        st = state_of(conn)
        if st.status != "empty":
            if st.status != "current":
                raise SchemaMismatch(refusal(url, st))
            return False
        Base.metadata.create_all(conn)
        conn.execute(insert(Meta), [dict(key="schema_version", value=str(SCHEMA_VERSION))])
        _stamp_new(conn, head())
        return True


# --------------------------------------------------------------------------------------------
# Upgrade

@dataclass
class UpgradeReport:
    """What :func:`upgrade` did.

    Attributes:
        url: the database (password masked).
        before: its revision before (None: it was empty and was created).
        after: its revision now (the head).
        backup: the copy of an SQLite file made before migrating, if any.
        applied: revisions applied, oldest first.
        pending_other_format: queued or running runs whose result format is not this lmee's
            (:data:`lmee_hpc.RESULT_FORMAT_VERSION`), by format; this lmee's workers skip them
            (:func:`lmee_hpc.store.queue.other_format_pending`).
    """

    url: str
    before: str | None
    after: str
    backup: Path | None = None
    applied: list[str] = field(default_factory=list)
    pending_other_format: dict[int, int] = field(default_factory=dict)


def _config(conn: Connection):
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.attributes["connection"] = conn
    return cfg


def _sqlite_file(url: str) -> Path | None:
    u = make_url(url)
    if u.get_backend_name() == "sqlite" and u.database and u.database != ":memory:":
        return Path(u.database).expanduser().resolve()
    return None


def backup_sqlite(path: Path, tag: str) -> Path:
    """Copy an SQLite database file (online backup: a consistent snapshot, WAL included) to
    ``<name>.before-<tag>.bak`` beside it (``.1.bak``, ``.2.bak``, … if that exists)."""
    dst = path.with_name(f"{path.name}.before-{tag}.bak")
    n = 0
    while dst.exists():
        n += 1
        dst = path.with_name(f"{path.name}.before-{tag}.{n}.bak")
    src = sqlite3.connect(str(path))
    try:
        out = sqlite3.connect(str(dst))
        try:
            src.backup(out)
        finally:
            out.close()
    finally:
        src.close()
    return dst


def upgrade(url: str | None = None, backup: bool = True) -> UpgradeReport:
    """Bring a database to the head revision in place; an empty one is created at head.

    The migrations run in one transaction under :func:`locked` (a second ``lmee db upgrade``
    waits, then finds nothing to do). Run ids and every stored number are kept.

    Args:
        url: database URL (see :func:`lmee_hpc.store.engine.resolve_url`).
        backup: copy an SQLite file before migrating (:func:`backup_sqlite`).

    Raises:
        StoreError: no such SQLite file, or the database cannot be reached.
        SchemaMismatch: the database is newer than this lmee, too old, or not lmee's.
    """
    url = resolve_url(url)
    path = _sqlite_file(url)
    if path is not None and not path.exists():
        raise StoreError(f"no database at {mask_url(url)}")
    engine = make_engine(url)
    try:
        with database_errors(url):
            return _upgrade(engine, url, path, backup)
    finally:
        engine.dispose()


def _upgrade(engine: Engine, url: str, path: Path | None, backup: bool) -> UpgradeReport:
    from alembic import command

    with consistent(engine) as conn:
        st = state_of(conn)
    rep = UpgradeReport(mask_url(url), st.revision, head())
    if st.status == "empty":
        create(engine, url)
    elif st.status != "current":
        if st.status != "older":
            raise SchemaMismatch(refusal(url, st))
        if backup and path is not None:
            rep.backup = backup_sqlite(path, head())
        with locked(engine, foreign_keys=False) as conn:
            st = state_of(conn)  # again, now that no one else can change it
            rep.before = st.revision
            if st.status == "older":
                if st.legacy:
                    stamp(conn, LEGACY_REVISION)
                known = revisions()
                rep.applied = known[known.index(st.revision) + 1:]
                command.upgrade(_config(conn), "head")
                _check_foreign_keys(conn)
            elif st.status != "current":
                raise SchemaMismatch(refusal(url, st))
    rep.pending_other_format = other_format_pending(engine)
    return rep


def _check_foreign_keys(conn: Connection) -> None:
    if conn.dialect.name != "sqlite":
        return
    bad = conn.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
    if bad:
        raise StoreError(f"the upgrade would leave {len(bad)} rows with broken references "
                         f"(first: table {bad[0][0]}, row {bad[0][1]}); nothing was changed")


def current(url: str | None = None) -> DbState:
    """The state of the database at ``url`` (it is not changed)."""
    url = resolve_url(url)
    path = _sqlite_file(url)
    if path is not None and not path.exists():
        raise StoreError(f"no database at {mask_url(url)}")
    engine = make_engine(url)
    try:
        with database_errors(url), consistent(engine) as conn:
            return state_of(conn)
    finally:
        engine.dispose()


def history() -> list[tuple[str, str]]:
    """(revision, first line of its docstring), oldest first."""
    revs = list(_script().walk_revisions())
    return [(r.revision, (r.doc or "").strip().splitlines()[0] if r.doc else "")
            for r in reversed(revs)]


# --------------------------------------------------------------------------------------------
# Developer tools

def upgrade_from_empty(engine: Engine) -> None:
    """Build the schema from nothing by running every revision (tests and :func:`new_revision`;
    users' new databases are created from the models, :func:`create`)."""
    from alembic import command

    with locked(engine, foreign_keys=False) as conn:
        command.upgrade(_config(conn), "head")


def new_revision(message: str, empty: bool = False) -> Path:
    """Write the next revision file: the difference between the schema that the existing
    revisions build (on a scratch SQLite database) and the models, as batch operations.

    Args:
        message: what the revision changes (its docstring and file name).
        empty: write an empty revision (data migrations) instead of comparing.

    Returns:
        The new file, to be read and completed by hand (server defaults, data, downgrade).
    """
    from alembic import command

    rev_id = f"{int(head()) + 1:04d}"
    with tempfile.TemporaryDirectory() as tmp:
        engine = make_engine(f"sqlite:///{tmp}/scratch.db")
        try:
            upgrade_from_empty(engine)
            with engine.connect() as conn:
                cfg = _config(conn)
                script = command.revision(cfg, message=message, autogenerate=not empty,
                                          rev_id=rev_id)
        finally:
            engine.dispose()
    return Path(script.path)


def main(argv: list[str] | None = None) -> int:
    """``python -m lmee_hpc.store.migrate revision -m MESSAGE [--empty]`` (developers)."""
    p = argparse.ArgumentParser(prog="python -m lmee_hpc.store.migrate",
                                description="Write the next schema revision of lmee_hpc.")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("revision", help="compare the models with the revisions; write the next")
    r.add_argument("-m", "--message", required=True, help="what the revision changes")
    r.add_argument("--empty", action="store_true", help="an empty revision (data migrations)")
    args = p.parse_args(argv)
    path = new_revision(args.message, empty=args.empty)
    print(f"wrote {path}: read it, complete it, and test it (tests/store/test_migrations.py)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Engines and opening a database: SQLite (default, ``sqlite:///lmee.db``) or PostgreSQL by URL.

:func:`open_store` creates a new database, or checks that an existing one is at this lmee's
schema revision (:mod:`lmee_hpc.store.migrate`; ``lmee db upgrade`` migrates).

SQLite connections get ``journal_mode=WAL``, ``busy_timeout`` and ``foreign_keys=ON`` in a connect
hook; write transactions start with ``BEGIN IMMEDIATE`` (so two workers never both read "queued"
and then both write). PostgreSQL URLs use psycopg 3: ``postgresql+psycopg://user:pw@host/db``
(``postgresql://`` is rewritten to that).
"""

from __future__ import annotations

import os
import re
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError
from sqlalchemy.orm import Session, sessionmaker

DEFAULT_URL = "sqlite:///lmee.db"
BUSY_TIMEOUT_MS = 60000


class StoreError(Exception):
    """The database cannot be used: bad URL, driver missing, unreachable, or another schema."""

    exit_code = 3


class SchemaMismatch(StoreError):
    """The database is at another schema revision than this lmee (or is not an lmee database)."""


#: pip requirement of each database driver (DBAPI module) an lmee URL may name.
_DRIVER_PACKAGES = {"psycopg": "psycopg[binary]", "psycopg2": "psycopg2-binary",
                    "pg8000": "pg8000", "asyncpg": "asyncpg"}


def _missing_driver(url: str, exc: ImportError) -> str:
    """One line: which driver the URL needs, and how to install it (password masked)."""
    u = make_url(url)
    module = exc.name or u.get_driver_name()
    if module == "psycopg":
        how = ("install the extra: `pip install '.[postgres]'` in the lmee_hpc source folder "
               "(or `bash scripts/setup.sh --postgres` there)")
    else:
        how = f"install it: `pip install '{_DRIVER_PACKAGES.get(module, module)}'`"
    what = "is not installed" if isinstance(exc, ModuleNotFoundError) else \
        f"does not import ({mask_text(str(exc), url).splitlines()[0] if str(exc) else '?'})"
    return (f"the database driver {module!r} of {u.drivername} URLs ({mask_url(url)}) {what}: "
            f"{how}")


def resolve_url(url: str | None = None) -> str:
    """The database URL: ``url``, else ``$LMEE_DB``, else ``sqlite:///lmee.db``."""
    url = url or os.environ.get("LMEE_DB") or DEFAULT_URL
    if "://" not in url:  # a bare file name
        url = f"sqlite:///{url}"
    if url.startswith("postgresql://") or url.startswith("postgres://"):
        url = "postgresql+psycopg://" + url.split("://", 1)[1]
    return url


def mask_url(url: str) -> str:
    """The URL with its password replaced by ``***`` (for every message that shows it)."""
    try:
        return make_url(url).render_as_string(hide_password=True)
    except ArgumentError:
        return re.sub(r"(://[^:/@]*:)[^@]*@", r"\1***@", url)


def mask_text(text: str, url: str) -> str:
    """Remove the password of ``url`` from any text (error messages of drivers)."""
    try:
        pw = make_url(url).password
    except ArgumentError:
        pw = None
    if pw:
        text = text.replace(str(pw), "***")
    return text.replace(url, mask_url(url))


def _sqlite_hooks(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _connect(dbapi_conn, _record):
        # Let SQLAlchemy emit BEGIN itself (pysqlite's implicit BEGIN is DEFERRED).
        dbapi_conn.isolation_level = None
        cur = dbapi_conn.cursor()
        cur.execute(f"PRAGMA busy_timeout={BUSY_TIMEOUT_MS}")
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.close()

    @event.listens_for(engine, "begin")
    def _begin(conn):
        mode = conn.get_execution_options().get("lmee_begin", "DEFERRED")
        conn.exec_driver_sql(f"BEGIN {mode}")


def make_engine(url: str | None = None, echo: bool = False) -> Engine:
    """Create the engine for ``url`` (see :func:`resolve_url`). No connection is opened yet."""
    url = resolve_url(url)
    try:
        u = make_url(url)
    except ArgumentError:
        raise StoreError(f"not a database URL: {mask_url(url)}") from None
    if u.get_backend_name() == "sqlite":
        if u.database and u.database != ":memory:":
            parent = Path(u.database).expanduser().resolve().parent
            if not parent.is_dir():
                raise StoreError(f"folder of the database does not exist: {parent}")
        kw = dict(connect_args={"check_same_thread": False, "timeout": BUSY_TIMEOUT_MS / 1000})
    elif u.get_backend_name() == "postgresql":
        kw = dict(pool_pre_ping=True, pool_size=2, max_overflow=4)
    else:
        raise StoreError(f"unsupported database {u.get_backend_name()!r} (sqlite or postgresql)")
    try:
        engine = create_engine(url, echo=echo, **kw)  # imports the driver
    except ImportError as exc:
        raise StoreError(_missing_driver(url, exc)) from None
    if u.get_backend_name() == "sqlite":
        _sqlite_hooks(engine)
    return engine


@dataclass
class Store:
    """An open database: the engine, a session factory and the results root (HDF5, logs)."""

    engine: Engine
    url: str
    results_root: Path

    @property
    def dialect(self) -> str:
        return self.engine.dialect.name

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A read-only session (deferred transaction)."""
        with Session(self.engine) as s:
            yield s

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A write transaction (``BEGIN IMMEDIATE`` on SQLite), committed on exit."""
        bind = self.engine.execution_options(lmee_begin="IMMEDIATE") \
            if self.dialect == "sqlite" else self.engine
        with sessionmaker(bind)() as s, s.begin():
            yield s

    def masked_url(self) -> str:
        return mask_url(self.url)

    def dispose(self) -> None:
        self.engine.dispose()


def default_results_root(url: str) -> Path:
    """``$LMEE_RESULTS``, else ``results/`` beside an SQLite file, else ``./results``."""
    env = os.environ.get("LMEE_RESULTS")
    if env:
        return Path(env).expanduser().resolve()
    u = make_url(url)
    if u.get_backend_name() == "sqlite" and u.database and u.database != ":memory:":
        return Path(u.database).expanduser().resolve().parent / "results"
    return Path("results").resolve()


@contextmanager
def database_errors(url: str) -> Iterator[None]:
    """Turn SQLAlchemy's errors into a :class:`StoreError` of one line that names the database
    with its password masked (drivers may quote the URL or the password)."""
    from sqlalchemy.exc import OperationalError, SQLAlchemyError

    try:
        yield
    except OperationalError as exc:
        raise StoreError(f"cannot open {mask_url(url)}: "
                         f"{mask_text(str(exc.orig), url).strip().splitlines()[0]}") from None
    except SQLAlchemyError as exc:
        raise StoreError(f"database error on {mask_url(url)}: "
                         f"{mask_text(str(exc), url).splitlines()[0]}") from None


def open_store(url: str | None = None, results_root: str | Path | None = None,
               create: bool = True) -> Store:
    """Open (and on first use create) the database; check that it is at this lmee's revision.

    A database at another revision is refused, never migrated here: ``lmee db upgrade``
    (:func:`lmee_hpc.store.migrate.upgrade`) is the one place that changes tables.

    Args:
        url: database URL (default ``$LMEE_DB`` or ``sqlite:///lmee.db``).
        results_root: folder of HDF5 files and run logs (default: see
            :func:`default_results_root`).
        create: create the tables in an empty database; if False an empty database is an error.

    Raises:
        SchemaMismatch: the database is at an older revision (``lmee db upgrade``), a newer one,
            or holds tables that are not ours.
        StoreError: the database cannot be reached, or its driver is not installed.
    """
    from . import migrate

    url = resolve_url(url)
    u = make_url(url)
    if (not create and u.get_backend_name() == "sqlite" and u.database
            and u.database != ":memory:" and not Path(u.database).expanduser().exists()):
        raise StoreError(f"no database at {mask_url(url)} (submit a job first, or give --db)")
    engine = make_engine(url)
    try:
        with database_errors(url):
            with migrate.consistent(engine) as conn:
                state = migrate.check(conn, url)
            if state.status == "empty":
                if not create:
                    raise StoreError(migrate.refusal(url, state))
                migrate.create(engine, url)
    except StoreError:
        engine.dispose()
        raise
    root = Path(results_root).resolve() if results_root else default_results_root(url)
    return Store(engine=engine, url=url, results_root=root)

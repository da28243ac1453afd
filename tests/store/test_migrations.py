"""Schema migrations: a database of the release before migrations is upgraded in place by
``lmee db upgrade`` and keeps every run, id and number; other revisions are refused; the
revisions build exactly the tables of the models.

The old database is ``data/schema2/lmee-schema2.db``, written by lmee at commit 69e8486 (schema
version 2, result format 1) through its own CLI with the stand-in pipeline::

    lmee submit old.yaml; lmee submit oldfail.yaml        # k = 1.5, 1.7, 1.9; steps 7 fails
    lmee worker --pipeline standin:run_scene --max-runs 2
    lmee worker --pipeline standin:run_scene --max-runs 1 --job oldfail

(2 runs DONE, 1 QUEUED, 1 FAILED). ``query.json`` is that lmee's ``lmee query -f json`` of it.
The absolute paths it stored (spec source, logs, HDF5 files) were then made relative, in both.
On PostgreSQL the same rows go into tables made from ``postgresql.sql``: the DDL that commit's
``create_all`` emits for PostgreSQL.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from sqlalchemy import Boolean, MetaData, create_engine, inspect, select, text
from sqlalchemy.types import JSON

from lmee_hpc import RESULT_FORMAT_VERSION
from lmee_hpc.store import migrate, open_store, queue
from lmee_hpc.store.engine import SchemaMismatch, StoreError, make_engine, resolve_url
from lmee_hpc.store.models import Base, Run

from svc import LMEE, backend_url, env, lmee, write_job

pytestmark = pytest.mark.serial  # subprocesses and databases: not under mpirun

DATA = Path(__file__).resolve().parent / "data" / "schema2"
#: The tables of schema version 2, parents first.
TABLES2 = ["jobs", "lmee_meta", "runs", "job_runs", "results", "curve_points"]
PK = {"jobs": "job_id", "lmee_meta": "key", "runs": "run_id", "job_runs": "job_id, run_id",
      "results": "run_id", "curve_points": "run_id, step"}


def _fixture_copy(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    dst = folder / "lmee.db"
    shutil.copy(DATA / "lmee-schema2.db", dst)  # never opened in place (no -wal files there)
    return dst


def schema2_database(kind: str, tmp_path: Path) -> str:
    """A database as lmee before migrations left it (see the module docstring)."""
    url = backend_url(kind, tmp_path)
    if kind == "sqlite":
        _fixture_copy(tmp_path)
        return url
    src_path = _fixture_copy(tmp_path / "schema2")
    src = create_engine(f"sqlite:///{src_path}")
    dst = create_engine(resolve_url(url))
    with dst.begin() as c:
        for stmt in (DATA / "postgresql.sql").read_text().split(";\n"):
            if stmt.strip():
                c.exec_driver_sql(stmt)
    md = MetaData()
    md.reflect(dst)
    with src.connect() as s, dst.begin() as d:
        for name in TABLES2:
            table = md.tables[name]
            rows = [dict(r) for r in s.execute(text(f"SELECT * FROM {name}")).mappings()]
            for col in table.columns:
                for r in rows:
                    v = r[col.name]
                    if isinstance(col.type, JSON) and isinstance(v, str):
                        r[col.name] = json.loads(v)
                    elif isinstance(col.type, Boolean) and v is not None:
                        r[col.name] = bool(v)
            if rows:
                d.execute(table.insert(), rows)
    src.dispose()
    dst.dispose()
    return url


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def old_db(request, tmp_path):
    return schema2_database(request.param, tmp_path)


def snapshot(url: str) -> dict[str, list[dict]]:
    """Every row of the schema-2 tables (without the columns later revisions added)."""
    eng = create_engine(resolve_url(url))
    md = MetaData()
    md.reflect(eng)
    out = {}
    with eng.connect() as c:
        for name in TABLES2:
            rows = c.execute(text(f"SELECT * FROM {name} ORDER BY {PK[name]}")).mappings()
            out[name] = []
            for r in rows:
                d = {k: v for k, v in r.items() if k != "result_format"}
                for col in md.tables[name].columns:  # SQLite JSON comes back as text
                    if isinstance(col.type, JSON) and isinstance(d.get(col.name), str):
                        d[col.name] = json.loads(d[col.name])
                    if isinstance(col.type, Boolean) and d.get(col.name) is not None:
                        d[col.name] = bool(d[col.name])
                out[name].append(d)
    eng.dispose()
    return out


def schema_diff(url: str) -> list:
    """Differences between the database's tables and the models (Alembic's comparison)."""
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    eng = make_engine(url)
    with eng.connect() as c:
        diff = compare_metadata(MigrationContext.configure(c, opts={"compare_type": True}),
                                Base.metadata)
    eng.dispose()
    return diff


def version_rows(url: str) -> list[str]:
    eng = create_engine(resolve_url(url))
    with eng.connect() as c:
        tables = set(eng.dialect.get_table_names(c))
        revs = (list(c.execute(text("SELECT version_num FROM alembic_version")).scalars())
                if "alembic_version" in tables else [])
    eng.dispose()
    return revs


def one_line(text_: str) -> str:
    lines = text_.strip().splitlines()
    assert len(lines) == 1, text_
    return lines[0]


# --------------------------------------------------------------------------------------------

def test_revisions_are_one_chain_named_by_their_files():
    from alembic.script import ScriptDirectory

    script = ScriptDirectory(str(migrate.MIGRATIONS))
    assert script.get_heads() == [migrate.head()]
    chain = [r.revision for r in reversed(list(script.walk_revisions()))]
    assert chain == migrate.revisions()
    for rev in script.walk_revisions():
        assert Path(rev.path).name.startswith(rev.revision + "_"), rev.path
    assert migrate.revisions()[0] == migrate.LEGACY_REVISION


def test_new_database_is_at_head_and_has_the_models_tables(db_url, tmp_path):
    from alembic.migration import MigrationContext

    st = open_store(db_url, tmp_path / "results")
    with st.engine.connect() as c:
        assert MigrationContext.configure(c).get_current_heads() == (migrate.head(),)
        assert c.execute(text("SELECT value FROM lmee_meta")).scalar() == "3"
    st.dispose()
    assert schema_diff(db_url) == []
    r = lmee("db", "upgrade", "--db", db_url)
    assert r.returncode == 0 and "nothing to do" in r.stdout, r.stderr


def test_revisions_from_nothing_build_the_models_tables(db_url):
    eng = make_engine(db_url)
    migrate.upgrade_from_empty(eng)
    eng.dispose()
    assert schema_diff(db_url) == []
    assert version_rows(db_url) == [migrate.head()]


def test_schema2_database_is_upgraded_in_place_and_keeps_its_runs(old_db, tmp_path):
    before = snapshot(old_db)
    assert len(before["runs"]) == 4 and len(before["results"]) == 2
    assert len(before["curve_points"]) == 8

    # Refused until upgraded: one line pointing to `lmee db upgrade`, exit 3, nothing written.
    for args in (["status"], ["query"], ["submit", write_job(tmp_path, name="early")]):
        r = lmee(*args, "--db", old_db)
        assert r.returncode == 3, (r.stdout, r.stderr)
        line = one_line(r.stderr)
        assert "older lmee_hpc" in line and "`lmee db upgrade`" in line and "0001" in line
    assert snapshot(old_db) == before and version_rows(old_db) == []

    r = lmee("db", "current", "--db", old_db, "--format", "json")
    assert r.returncode == 0, r.stderr
    cur = json.loads(r.stdout)
    assert (cur["revision"], cur["status"], cur["head"]) == ("0001", "older", migrate.head())
    assert lmee("db", "current", "--db", old_db, "--check").returncode == 3

    r = lmee("db", "upgrade", "--db", old_db)
    assert r.returncode == 0, r.stderr
    assert f"upgraded from revision 0001 to {migrate.head()}" in r.stdout
    assert version_rows(old_db) == [migrate.head()]
    assert schema_diff(old_db) == []

    # Every row of the old tables is as it was: ids, states, numbers, curves, memberships.
    after = snapshot(old_db)
    after["lmee_meta"] = [dict(r, value="2") for r in after["lmee_meta"]]  # 2 → 3 on purpose
    assert after == before
    eng = create_engine(resolve_url(old_db))
    with eng.connect() as c:
        assert set(c.execute(select(Run.result_format)).scalars()) == {1}
    eng.dispose()
    if old_db.startswith("sqlite"):
        (bak,) = tmp_path.glob("lmee.db.before-*.bak")
        assert migrate.current(f"sqlite:///{bak}").status == "older"

    # `lmee query` answers as the old lmee did, plus the result format and the per-quantity
    # error columns (read from the record: empty for runs that never had them).
    rows = json.loads(lmee("query", "--db", old_db, "--format", "json").stdout)
    assert [r.pop("result_format") for r in rows] == [1, 1, 1, 1]
    from lmee_hpc.store.query import RECORD_COLUMNS
    assert [[r.pop(k) for k in RECORD_COLUMNS] for r in rows] == [[None] * len(RECORD_COLUMNS)] * 4
    assert rows == json.loads((DATA / "query.json").read_text())

    # And it works on: a new job, submit → worker → query. The old queued run is run too while
    # this lmee makes format 1; after a format change it is left alone (and counted in a note).
    spec = write_job(tmp_path, name="new", grid={"k": [1.6, 1.8]})
    r = lmee("submit", spec, "--db", old_db)
    assert r.returncode == 0 and "2 new runs queued" in r.stdout, r.stderr
    w = lmee("worker", "--db", old_db, "--results", tmp_path / "results", "--pipeline",
             "standin:run_scene", "--idle-exit", "--poll", "0.1")
    assert w.returncode == 0, w.stderr
    same = RESULT_FORMAT_VERSION == 1
    assert f"{3 if same else 2} done, 0 failed" in w.stderr
    rows = json.loads(lmee("query", "--db", old_db, "--format", "json").stdout)
    assert [r["state"] for r in rows] == (["DONE"] * 2 + ["DONE" if same else "QUEUED"]
                                          + ["FAILED"] + ["DONE"] * 2)
    assert [r["result_format"] for r in rows] == [1] * 4 + [RESULT_FORMAT_VERSION] * 2
    old = {r["run_id"]: r for r in json.loads((DATA / "query.json").read_text())}
    for r in rows:
        if r["run_id"] in old and old[r["run_id"]]["state"] == "DONE":
            assert r["gauge_factor"] == old[r["run_id"]]["gauge_factor"]
    q = lmee("query", "--db", old_db, "--where", "result_format == 1", "--format", "json")
    assert q.returncode == 0, q.stderr
    assert len(json.loads(q.stdout)) == (6 if same else 4)
    q = lmee("query", "--db", old_db, "--where", "result_format > 1", "--format", "json")
    assert len(json.loads(q.stdout)) == (0 if same else 2)


def test_other_revisions_are_refused_with_the_way_out(db_url, tmp_path):
    open_store(db_url, tmp_path).dispose()
    eng = create_engine(resolve_url(db_url))

    def set_rev(sql):
        with eng.begin() as c:
            c.execute(text(sql))

    set_rev("UPDATE alembic_version SET version_num = '0001'")
    with pytest.raises(SchemaMismatch, match=r"older lmee_hpc .*`lmee db upgrade`"):
        open_store(db_url, tmp_path)
    set_rev("UPDATE alembic_version SET version_num = '9999'")
    with pytest.raises(SchemaMismatch, match="newer lmee_hpc .*9999.*: upgrade lmee_hpc"):
        open_store(db_url, tmp_path)
    r = lmee("db", "upgrade", "--db", db_url)
    assert r.returncode == 3 and "upgrade lmee_hpc" in one_line(r.stderr)
    set_rev("DROP TABLE alembic_version")
    set_rev("UPDATE lmee_meta SET value = '1'")
    with pytest.raises(SchemaMismatch, match="schema version 1, older than `lmee db upgrade`"):
        open_store(db_url, tmp_path)
    assert lmee("db", "upgrade", "--db", db_url).returncode == 3
    set_rev("DELETE FROM lmee_meta")
    with pytest.raises(SchemaMismatch, match="no lmee schema version"):
        open_store(db_url, tmp_path)
    eng.dispose()


def test_workers_at_an_old_database_refuse_and_one_upgrade_migrates(old_db, tmp_path):
    before = snapshot(old_db)
    args = ["worker", "--db", old_db, "--results", tmp_path / "results", "--pipeline",
            "standin:run_scene", "--idle-exit"]
    procs = [subprocess.Popen([str(LMEE), *map(str, args)], env=env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 3 and "`lmee db upgrade`" in one_line(err), err
    assert snapshot(old_db) == before and version_rows(old_db) == []

    procs = [subprocess.Popen([str(LMEE), "db", "upgrade", "--db", old_db], env=env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        outs.append(out)
    assert sum("upgraded from revision 0001" in o for o in outs) == 1, outs
    assert sum("already at revision" in o for o in outs) == 1, outs
    assert version_rows(old_db) == [migrate.head()]
    assert len(snapshot(old_db)["results"]) == 2


def test_the_revision_is_read_from_one_snapshot(old_db):
    """An upgrade that commits while another process reads the revision is seen whole or not
    at all. Under PostgreSQL's READ COMMITTED the table list and ``lmee_meta`` were read from
    two snapshots, and a second ``lmee db upgrade`` refused the database half-way through the
    first one's commit ("schema version 3 but no alembic_version table")."""
    eng = make_engine(old_db)
    try:
        with migrate.consistent(eng) as conn:
            conn.execute(text("SELECT count(*) FROM lmee_meta")).scalar()  # the snapshot starts
            migrate.upgrade(old_db, backup=False)  # commits from another connection
            seen = migrate.state_of(conn)
    finally:
        eng.dispose()
    assert (seen.status, seen.revision, seen.legacy) == ("older", migrate.LEGACY_REVISION, True)
    assert migrate.current(old_db).status == "current"


def test_runs_of_an_older_result_format_stay_beside_new_ones(store, monkeypatch):
    """After a result-format bump the same job file is a new job with new runs; the old runs
    keep their ids and numbers, are not claimed by the new lmee, and are told apart in queries."""
    import lmee_hpc
    import lmee_hpc.spec.job as jobmod
    from lmee_hpc.spec.job import job_from_data
    from lmee_hpc.store.query import query_rows

    doc = {"name": "fmt", "geometry": {"family": "linear", "n": 2},
           "loading": {"lambda_max": 1.2, "steps": 3}, "sweep": {"grid": {"k": [1.5, 1.7]}}}
    job1, _ = job_from_data(doc)
    plans1, id1 = job1.expand(), job1.job_id()
    queue.submit(store, job1, plans1)
    c = queue.claim(store, "w", 30)
    assert c is not None
    queue.fail(store, c, "X", "stand-in")  # one run ends; the other stays queued (format 1)

    old_fmt, new_fmt = RESULT_FORMAT_VERSION, RESULT_FORMAT_VERSION + 1
    monkeypatch.setattr(lmee_hpc, "RESULT_FORMAT_VERSION", new_fmt)
    monkeypatch.setattr(jobmod, "RESULT_FORMAT_VERSION", new_fmt)
    job2, _ = job_from_data(doc)
    plans2 = job2.expand()
    assert job2.job_id() != id1
    assert not {p.run_id for p in plans2} & {p.run_id for p in plans1}
    rep = queue.submit(store, job2, plans2)
    assert (rep.job_existed, rep.n_new) == (False, 2)
    assert queue.pending_count(store) == 2            # the format-1 queued run is not ours
    claimed = []
    while (c := queue.claim(store, "w", 30)) is not None:
        claimed.append(c.run_id)
    assert sorted(claimed) == sorted(p.run_id for p in plans2)
    assert queue.other_format_pending(store) == {old_fmt: 1}

    rows = query_rows(store, jobs=["fmt"])
    assert sorted((r["result_format"], r["run_id"]) for r in rows) == sorted(
        [(old_fmt, p.run_id) for p in plans1] + [(new_fmt, p.run_id) for p in plans2])
    old = query_rows(store, where=f"result_format == {old_fmt}")
    assert {r["run_id"] for r in old} == {p.run_id for p in plans1}

    from typer.testing import CliRunner

    from lmee_hpc.cli import get_app

    r = CliRunner().invoke(get_app(), ["status", "--db", store.url])
    assert r.exit_code == 0, r.output
    assert f"note: 1 queued or running run(s) have result format {old_fmt}" in r.output


def test_revision_tool_writes_the_next_revision(tmp_path, monkeypatch):
    """The developer command compares the migrated schema with the models: they agree, so the
    next revision it writes is empty."""
    copy = tmp_path / "migrations"
    shutil.copytree(migrate.MIGRATIONS, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(migrate, "MIGRATIONS", copy)
    nxt = f"{int(migrate.head()) + 1:04d}"
    path = migrate.new_revision("add a table")
    assert path.parent == copy / "versions" and path.name == f"{nxt}_add_a_table.py"
    src = path.read_text()
    assert f"revision = '{nxt}'" in src or f'revision = "{nxt}"' in src
    body = src.split("def upgrade() -> None:")[1].split("def downgrade")[0]
    assert "op." not in body, body
    assert migrate.head() == nxt


def test_a_failing_revision_leaves_the_database_as_it_was(old_db, tmp_path, monkeypatch):
    """All missing revisions run in one transaction: when the last one fails, the ones before
    it are rolled back too, and the old database is untouched (still revision 0001)."""
    copy = tmp_path / "migrations"
    shutil.copytree(migrate.MIGRATIONS, copy, ignore=shutil.ignore_patterns("__pycache__"))
    nxt = f"{int(migrate.head()) + 1:04d}"
    (copy / "versions" / f"{nxt}_broken.py").write_text(
        f'"""A revision that fails half-way."""\n\n'
        f'import sqlalchemy as sa\nfrom alembic import op\n\n'
        f'revision = "{nxt}"\ndown_revision = "{migrate.head()}"\nbranch_labels = None\n'
        f'depends_on = None\n\n\ndef upgrade():\n'
        f'    op.create_table("scratch", sa.Column("x", sa.Integer(), primary_key=True))\n'
        f'    op.execute("INSERT INTO no_such_table VALUES (1)")\n\n\ndef downgrade():\n'
        f'    pass\n')
    monkeypatch.setattr(migrate, "MIGRATIONS", copy)
    before = snapshot(old_db)
    with pytest.raises(StoreError, match="no_such_table"):
        migrate.upgrade(old_db, backup=False)
    assert version_rows(old_db) == []
    assert migrate.current(old_db).status == "older"
    assert snapshot(old_db) == before
    eng = create_engine(resolve_url(old_db))
    with eng.connect() as c:
        cols = {col["name"] for col in inspect(c).get_columns("runs")}
        assert "result_format" not in cols and "scratch" not in inspect(c).get_table_names()
    eng.dispose()

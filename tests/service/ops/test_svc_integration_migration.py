"""Migration 0012 (the zone's integration mode): an existing zone keeps its row and is `direct`, as it was
served before; downgrade drops the column. SQLite and PostgreSQL."""

from __future__ import annotations

from sqlalchemy import create_engine, text

from service.db.migrate import current, upgrade


def test_migration_0012_on_sqlite(tmp_path):
    _existing_zones_stay_direct(f"sqlite:///{tmp_path / 'old.db'}")


def test_migration_0012_on_postgresql():
    from svc_testlib import postgres_url

    _existing_zones_stay_direct(postgres_url())


def _existing_zones_stay_direct(url: str) -> None:
    from alembic import command

    from service.db.migrate import alembic_config

    engine = create_engine(url)
    try:
        upgrade(engine, "0011")
        with engine.begin() as conn:
            conn.execute(text(
                "INSERT INTO zones (id, family, title, auto_mu, created_at, created_by, updated_at, version, "
                "revision_seq, time_zone) VALUES ('z1', 'a', '', true, '2026-12-16 00:00:00', 't', "
                "'2026-12-16 00:00:00', 3, 1, 'Europe/Berlin')"
            ))  # fmt: skip
        upgrade(engine, "0012")
        assert current(engine) == "0012"
        with engine.connect() as conn:
            row = conn.execute(text("SELECT version, time_zone, integration FROM zones")).one()
        assert tuple(row) == (3, "Europe/Berlin", "direct")
        with engine.begin() as conn:
            command.downgrade(alembic_config(conn), "0011")
        assert current(engine) == "0011"
        with engine.connect() as conn:
            cols = conn.execute(text("SELECT * FROM zones")).keys()
        assert "integration" not in cols and "time_zone" in cols
    finally:
        engine.dispose()

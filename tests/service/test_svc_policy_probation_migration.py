"""Migration 0010 (the zone row's probation state): an existing zone, distrusted or not, keeps its row and
gets no probation and a count of 0 (its next distrust sets both); downgrade drops the columns. SQLite and
PostgreSQL."""

from __future__ import annotations

from sqlalchemy import create_engine, text

from service.db.migrate import current, upgrade


def test_migration_0010_on_sqlite(tmp_path):
    _keeps_the_zone(f"sqlite:///{tmp_path / 'old.db'}")


def test_migration_0010_on_postgresql():
    from svc_testlib import postgres_url

    _keeps_the_zone(postgres_url())


def _keeps_the_zone(url: str) -> None:
    from alembic import command

    from service.db.migrate import alembic_config

    engine = create_engine(url)
    try:
        upgrade(engine, "0009")
        with engine.begin() as conn:
            conn.execute(text(
                "INSERT INTO zones (id, family, title, auto_mu, created_at, created_by, updated_at, version, "
                "revision_seq, time_zone, policy_distrusted_at, policy_distrust_share) VALUES ('z1', 'a', '', "
                "true, '2026-12-16 00:00:00', 't', '2026-12-16 00:00:00', 3, 1, 'UTC', '2026-12-20 06:00:00', 0.4)"
            ))  # fmt: skip
        upgrade(engine)
        assert current(engine) == "0010"
        with engine.connect() as conn:
            row = conn.execute(text(
                "SELECT version, policy_distrust_share, policy_probation_at, policy_probation_count FROM zones"
            )).one()  # fmt: skip
        assert tuple(row) == (3, 0.4, None, 0)
        with engine.begin() as conn:
            cfg = alembic_config(conn)
            command.downgrade(cfg, "0009")
        assert current(engine) == "0009"
        with engine.connect() as conn:
            cols = conn.execute(text("SELECT * FROM zones")).keys()
        assert "policy_probation_at" not in cols and "policy_distrusted_at" in cols
    finally:
        engine.dispose()

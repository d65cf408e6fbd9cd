"""Migration 0011 (the zone row's probation state): an existing zone, distrusted or not, keeps its row and
gets no probation and a count of 0 (its next distrust sets both); downgrade drops the columns. SQLite and
PostgreSQL."""

from __future__ import annotations

from sqlalchemy import create_engine, text

from service.db.migrate import current, upgrade


def test_migration_0011_on_sqlite(tmp_path):
    _keeps_the_zone(f"sqlite:///{tmp_path / 'old.db'}")


def test_migration_0011_on_postgresql():
    from svc_testlib import postgres_url

    _keeps_the_zone(postgres_url())


def _keeps_the_zone(url: str) -> None:
    from alembic import command

    from service.db.migrate import alembic_config

    engine = create_engine(url)
    try:
        upgrade(engine, "0010")
        with engine.begin() as conn:
            conn.execute(text(
                "INSERT INTO zones (id, family, title, auto_mu, created_at, created_by, updated_at, version, "
                "revision_seq, time_zone, policy_distrusted_at, policy_distrust_share) VALUES ('z1', 'a', '', "
                "true, '2026-12-16 00:00:00', 't', '2026-12-16 00:00:00', 3, 1, 'UTC', '2026-12-20 06:00:00', 0.4)"
            ))  # fmt: skip
        upgrade(engine, "0011")
        assert current(engine) == "0011"
        with engine.connect() as conn:
            row = conn.execute(text(
                "SELECT version, policy_distrust_share, policy_probation_at, policy_probation_count FROM zones"
            )).one()  # fmt: skip
        assert tuple(row) == (3, 0.4, None, 0)
        with engine.begin() as conn:
            cfg = alembic_config(conn)
            command.downgrade(cfg, "0010")
        assert current(engine) == "0010"
        with engine.connect() as conn:
            cols = conn.execute(text("SELECT * FROM zones")).keys()
        assert "policy_probation_at" not in cols and "policy_distrusted_at" in cols
    finally:
        engine.dispose()


def test_trust_changes_round_trip_on_sqlite(tmp_path):
    _round_trip(f"sqlite:///{tmp_path / 'rt.db'}")


def test_trust_changes_round_trip_on_postgresql():
    from svc_testlib import postgres_url

    _round_trip(postgres_url())


def _round_trip(url: str) -> None:
    """The safety layer's writes (service.actions.repository.apply_trust_change): distrusted with its
    probation time, a refused write at a stale version, the probation, restored; each bumps the version and
    adds a registry row."""
    from service.actions.repository import apply_trust_change
    from service.actions.safety.trust import TrustChange, TrustEvent
    from service.db.models import PolicyTrustEvent, Zone

    engine = create_engine(url)
    try:
        upgrade(engine)
        with engine.begin() as conn:
            conn.execute(Zone.__table__.insert().values(id="z1", family="a", created_by="t", version=3))
        t = 1.8e9
        assert apply_trust_change(
            engine, "z1", 3, TrustChange(TrustEvent.DISTRUSTED, t, 0.4, t + 3600, 1), "bad"
        )
        assert not apply_trust_change(engine, "z1", 3, TrustChange(TrustEvent.PROBATION, t, 0, t, 1), "stale")
        assert apply_trust_change(
            engine, "z1", 4, TrustChange(TrustEvent.PROBATION, t + 3600, 0, t + 3600, 1), "p"
        )
        with engine.connect() as conn:
            cols = (
                Zone.version,
                Zone.policy_distrusted_at,
                Zone.policy_probation_at,
                Zone.policy_probation_count,
            )
            row = conn.execute(Zone.__table__.select().with_only_columns(*cols)).one()
            assert row[0] == 5 and row[1] is None and row[2].timestamp() == t + 3600 and row[3] == 1
            assert apply_trust_change(
                engine, "z1", 5, TrustChange(TrustEvent.RESTORED, t + 9e4, 0, None, 0), "ok"
            )
            row = conn.execute(Zone.__table__.select().with_only_columns(*cols)).one()
            events = conn.execute(
                PolicyTrustEvent.__table__.select()
                .with_only_columns(PolicyTrustEvent.event, PolicyTrustEvent.actor)
                .order_by(PolicyTrustEvent.id)
            ).all()
        assert tuple(row) == (6, None, None, 0)
        assert [tuple(e) for e in events] == [
            ("distrusted", "safety-layer"),
            ("probation", "safety-layer"),
            ("restored", "safety-layer"),
        ]
    finally:
        engine.dispose()

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from service.db.models import SpecRevision


def by_id(session: Session, spec_id: int | None) -> SpecRevision | None:
    return session.get(SpecRevision, spec_id) if spec_id is not None else None


def history(session: Session, zone_id: str, limit: int, before: int | None) -> list[SpecRevision]:
    q = select(SpecRevision).where(SpecRevision.zone_id == zone_id)
    if before is not None:
        q = q.where(SpecRevision.revision < before)
    return list(session.scalars(q.order_by(SpecRevision.revision.desc()).limit(limit)))


def add(session: Session, rev: SpecRevision) -> None:
    session.add(rev)
    session.flush()


def by_revision(session: Session, zone_id: str, revision: int) -> SpecRevision | None:
    q = select(SpecRevision).where(SpecRevision.zone_id == zone_id, SpecRevision.revision == revision)
    return session.scalar(q)


def count(session: Session, zone_id: str) -> int:
    return int(session.scalar(select(func.count()).where(SpecRevision.zone_id == zone_id)) or 0)

"""One commit point per request: the session dependency commits or rolls back, and after-commit work
(serving a new policy in this process) runs only once the change is durable."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.orm import sessionmaker

from service.db.unit_of_work import after_commit, unit_of_work

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture()
def sessions(tmp_path: Path) -> sessionmaker:
    engine = create_engine(f"sqlite:///{tmp_path / 'uow.db'}")
    with engine.begin() as conn:
        conn.execute(text("CREATE TABLE t (x INTEGER)"))
    return sessionmaker(engine, expire_on_commit=False)


def _rows(sessions: sessionmaker) -> list[int]:
    with sessions() as s:
        return [r[0] for r in s.execute(text("SELECT x FROM t ORDER BY x"))]


def test_commit_then_hooks_in_order_and_they_see_the_committed_rows(sessions: sessionmaker) -> None:
    seen: list[tuple[str, list[int]]] = []
    uow = unit_of_work(sessions)
    s = next(uow)
    s.execute(text("INSERT INTO t VALUES (1)"))
    after_commit(s, lambda: seen.append(("first", _rows(sessions))))
    after_commit(s, lambda: seen.append(("second", _rows(sessions))))
    assert seen == []  # nothing runs before the commit
    with pytest.raises(StopIteration):
        next(uow)
    assert seen == [("first", [1]), ("second", [1])]


def test_an_error_rolls_back_and_drops_the_hooks(sessions: sessionmaker) -> None:
    ran: list[str] = []
    uow = unit_of_work(sessions)
    s = next(uow)
    s.execute(text("INSERT INTO t VALUES (2)"))
    after_commit(s, lambda: ran.append("hook"))
    with pytest.raises(ValueError):
        uow.throw(ValueError("the handler failed"))
    assert ran == [] and _rows(sessions) == []
    # The next request on a recycled session starts without the dropped hook.
    uow = unit_of_work(sessions)
    s = next(uow)
    with pytest.raises(StopIteration):
        next(uow)
    assert ran == []


def test_a_failing_hook_is_logged_and_the_rest_still_run(
    sessions: sessionmaker, caplog: pytest.LogCaptureFixture
) -> None:
    ran: list[str] = []
    uow = unit_of_work(sessions)
    s = next(uow)
    s.execute(text("INSERT INTO t VALUES (3)"))
    after_commit(s, lambda: 1 / 0)
    after_commit(s, lambda: ran.append("second"))
    with caplog.at_level(logging.ERROR, logger="dcopilot.db"), pytest.raises(StopIteration):
        next(uow)
    assert ran == ["second"] and _rows(sessions) == [3]
    assert "the change is committed" in caplog.text


def test_no_service_code_commits_on_its_own() -> None:
    """Only the session dependency commits (migrations and the CLI run outside requests)."""
    offenders = []
    for path in sorted((ROOT / "service").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("service/migrations/") or rel == "service/db/unit_of_work.py":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"\bsession\.commit\(|\bs\.commit\(", line):
                offenders.append(f"{rel}:{i}")
    assert offenders == []

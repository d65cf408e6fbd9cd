"""``python -m service`` / ``dcopilot-service``: serve, migrate, create-key, revoke-key, openapi, and ``ctl``
(the operator CLI over HTTP, also installed as ``dcopilot``).

The admin commands are quiet: they print their result, not the migrations' INFO lines (``-v`` shows them).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

# Policy forwards are tiny matmuls: BLAS thread pools only add latency jitter on a busy host.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

if TYPE_CHECKING:
    from service.settings import Settings


def _serve(args: argparse.Namespace, settings: Settings) -> int:
    import uvicorn

    from service.app import create_app

    if args.models_dir:
        settings.models_dir = Path(args.models_dir)
    from service.logs import uvicorn_log_config

    uvicorn.run(
        create_app(settings),
        host=args.host or settings.host,
        port=args.port if args.port is not None else settings.port,
        log_level=args.log_level,
        access_log=settings.access_log,
        log_config=uvicorn_log_config(),  # uvicorn's lines in the service's one format
    )
    return 0


def _migrate(args: argparse.Namespace, settings: Settings) -> int:
    from service.db.engine import make_engine
    from service.db.migrate import current, upgrade

    engine = make_engine(settings.database_url)
    before = current(engine)
    upgrade(engine, args.revision)
    after = current(engine)
    print(
        f"database at revision {after}"
        + (f" (was {before or 'empty'})" if after != before else " (up to date)")
    )
    return 0


def _create_key(args: argparse.Namespace, settings: Settings) -> int:
    from service import audit
    from service.auth import create_key
    from service.db.engine import make_engine, make_session_factory
    from service.db.migrate import upgrade

    engine = make_engine(settings.database_url)
    upgrade(engine)
    with make_session_factory(engine).begin() as session:
        row, key = create_key(session, args.role, args.name)
        print(key)
        print(
            f"created {row.role} key {row.key_prefix}… for {row.name!r}; it is shown only once",
            file=sys.stderr,
        )
    audit.record("key.created", _cli_actor(), "", name=row.name, role=row.role, key_prefix=row.key_prefix)
    return 0


def _cli_actor() -> str:
    """Who ran an admin command: the operating-system user (the database knows no one else)."""
    import getpass

    try:
        return f"cli:{getpass.getuser()}"
    except Exception:  # no user name in a bare container
        return "cli"


def _revoke_key(args: argparse.Namespace, settings: Settings) -> int:
    from service import audit
    from service.auth import revoke_key
    from service.db.engine import make_engine, make_session_factory

    with make_session_factory(make_engine(settings.database_url)).begin() as session:
        n = revoke_key(session, args.key_prefix)
    if n:
        audit.record("key.revoked", _cli_actor(), "", key=args.key_prefix, keys_revoked=n)
    print(f"revoked {n} key(s)")
    return 0 if n else 1


def _pin_artefacts(args: argparse.Namespace, settings: Settings) -> int:
    """Pin (trust) artefact folders after review: their manifest hash goes into the pin file."""
    from policy_artefact import ArtefactError, load_artefact
    from policy_artefact.pins import PINS_FILE, pin

    models = Path(args.models_dir) if args.models_dir else settings.models_dir
    path = Path(args.pins) if args.pins else settings.artefact_pins or models / PINS_FILE
    names = args.families or sorted(
        p.name for p in models.iterdir() if p.is_dir() and (p / "manifest.json").is_file()
    )
    updates = {}
    for name in names:
        try:
            art = load_artefact(models / name)
        except ArtefactError as exc:
            print(f"{name}: not pinned: {exc}", file=sys.stderr)
            return 1
        if art.family != name:
            print(f"{name}: not pinned: the folder holds family {art.family!r}", file=sys.stderr)
            return 1
        updates[name] = art.version_hash
        print(f"{name}: {art.artefact_version} manifest sha256 {art.version_hash}")
    pin(path, updates)
    print(f"pinned {len(updates)} artefact(s) in {path}")
    return 0


def _openapi(args: argparse.Namespace, settings: Settings) -> int:
    import yaml

    from service.app import create_app

    sys.stdout.write(yaml.safe_dump(create_app(settings).openapi(), sort_keys=False, allow_unicode=True))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["ctl"]:  # the HTTP CLI: no settings, no database, nothing heavy imported
        from service.ctl.cli import main as ctl_main

        return ctl_main(argv[1:])
    from pydantic import ValidationError
    from pydantic_settings import SettingsError

    from service.settings import ROLES, Settings, settings_error_line

    parser = argparse.ArgumentParser(prog="dcopilot-service", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("serve", help="run the HTTP service (uvicorn, one worker)")
    p.add_argument("--host", default=None, help="default DCOPILOT_HOST (127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="default DCOPILOT_PORT (8000)")
    p.add_argument("--models-dir", default=None, help="default DCOPILOT_MODELS_DIR (models)")
    p.add_argument("--log-level", default="info")
    p.set_defaults(func=_serve)
    p = sub.add_parser("migrate", help="apply the Alembic migrations to DCOPILOT_DATABASE_URL")
    p.add_argument("--revision", default="head")
    p.set_defaults(func=_migrate)
    p = sub.add_parser("create-key", help="create an API key (stored hashed) and print it once")
    p.add_argument("--role", required=True, choices=ROLES)
    p.add_argument("--name", required=True)
    p.set_defaults(func=_create_key)
    p = sub.add_parser("revoke-key", help="revoke an API key by its prefix or id")
    p.add_argument("key_prefix")
    p.set_defaults(func=_revoke_key)
    p = sub.add_parser("pin-artefacts", help="trust artefact folders: pin their manifest hashes")
    p.add_argument("families", nargs="*", help="folders to pin (default: every artefact folder)")
    p.add_argument("--models-dir", default=None, help="default DCOPILOT_MODELS_DIR (models)")
    p.add_argument(
        "--pins", default=None, help="default DCOPILOT_ARTEFACT_PINS (<models>/artefact-pins.json)"
    )
    p.set_defaults(func=_pin_artefacts)
    p = sub.add_parser("openapi", help="print the OpenAPI document (YAML)")
    p.set_defaults(func=_openapi)
    p = sub.add_parser(
        "ctl", help="the operator CLI over HTTP (same as `dcopilot`; `ctl --help`)", add_help=False
    )
    p.set_defaults(func=None)
    parser.add_argument("-v", "--verbose", action="store_true", help="log the migrations and start-up (INFO)")
    args = parser.parse_args(argv)
    try:
        settings = Settings()
    except (ValidationError, SettingsError) as exc:  # one line naming the setting, no traceback
        print(f"dcopilot-service: {settings_error_line(exc)}", file=sys.stderr)
        return 2
    _configure_logging(args, settings)
    return int(args.func(args, settings))


def _configure_logging(args: argparse.Namespace, settings: Settings) -> None:
    """serve logs at INFO (its own lines); admin commands at WARNING; alembic's per-step INFO lines only
    with -v or --log-level debug. One format (DCOPILOT_LOG_FORMAT) for every line."""
    from service.logs import configure

    verbose = args.verbose or getattr(args, "log_level", "") == "debug"
    level = logging.INFO if verbose or args.command == "serve" else logging.WARNING
    configure(settings.log_format, level)
    if not verbose:
        logging.getLogger("alembic").setLevel(logging.WARNING)


if __name__ == "__main__":
    raise SystemExit(main())

"""``dcopilot`` (also ``python -m service ctl``): the operator CLI over the REST API.

  dcopilot zones list | zones show ZONE
  dcopilot specs list ZONE | specs preview ZONE ... | specs post ZONE ... --reason WHY
      (values in another unit: --psi temperature_setpoint=75 --units temperature_setpoint=F)
  dcopilot specs rollback ZONE REVISION --reason WHY [--dry-run]
  dcopilot keys list

The service URL and key come from --url/--key or DCOPILOT_URL/DCOPILOT_API_KEY. Exit codes: 0 done, 1 the
service refused (its error is printed), 2 bad usage, 3 service unreachable or failing (5xx).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from typing import Any

from service.ctl.client import ApiError, Client, UnreachableError
from service.ctl.commands import (
    RefusedError,
    UsageError,
    keys_list,
    specs_list,
    specs_post,
    specs_preview,
    specs_rollback,
    zones_list,
    zones_show,
)

EXIT_OK, EXIT_REFUSED, EXIT_USAGE, EXIT_UNAVAILABLE = 0, 1, 2, 3
DEFAULT_URL = "http://127.0.0.1:8000"


def _spec_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("zone")
    p.add_argument("--psi", action="append", metavar="NAME=VALUE", help="SLA value (repeat); omitted: keep")
    p.add_argument("--mu", action="append", metavar="NAME=VALUE", help="dynamics value; omitted: estimate")
    p.add_argument("--allow-extrapolation", action="store_true", help="accept outside the trained envelope")
    p.add_argument(
        "--units",
        action="append",
        metavar="NAME=UNIT",
        help="the unit a --psi/--mu value is given in (repeat), e.g. temperature_setpoint=F: the service "
        "converts it (the preview shows both)",
    )


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="dcopilot", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    top.add_argument(
        "--url", default=os.environ.get("DCOPILOT_URL", DEFAULT_URL), help="default DCOPILOT_URL"
    )
    top.add_argument("--key", default=os.environ.get("DCOPILOT_API_KEY"), help="default DCOPILOT_API_KEY")
    top.add_argument("--timeout", type=float, default=30.0, help="seconds per request")
    top.add_argument("--json", action="store_true", help="print the service's JSON instead of a table")
    groups = top.add_subparsers(dest="group", required=True)

    zones = groups.add_parser("zones", help="zones and their state").add_subparsers(dest="cmd", required=True)
    zones.add_parser("list", help="every zone: SLA, controller, trust, active SLA").set_defaults(
        func=zones_list
    )
    p = zones.add_parser("show", help="one zone in detail")
    p.add_argument("zone")
    p.set_defaults(func=zones_show)

    specs = groups.add_parser("specs", help="spec revisions").add_subparsers(dest="cmd", required=True)
    p = specs.add_parser("list", help="a zone's revisions, newest first")
    p.add_argument("zone")
    p.add_argument("--limit", type=int, default=20)
    p.set_defaults(func=specs_list)
    p = specs.add_parser("preview", help="validate a spec and show what it would change (writes nothing)")
    _spec_options(p)
    p.set_defaults(func=specs_preview)
    p = specs.add_parser("post", help="preview, then post and activate a spec")
    _spec_options(p)
    p.add_argument("--reason", required=True, help="why (recorded with who and when)")
    p.add_argument("--dry-run", action="store_true", help="stop after the preview")
    p.set_defaults(func=specs_post)
    p = specs.add_parser("rollback", help="re-activate an earlier revision as a new revision")
    p.add_argument("zone")
    p.add_argument("revision", type=int)
    p.add_argument("--reason", required=True)
    p.add_argument("--allow-extrapolation", action="store_true")
    p.add_argument("--dry-run", action="store_true", help="show what it would activate, then stop")
    p.set_defaults(func=specs_rollback)

    keys = groups.add_parser("keys", help="API keys (admin)").add_subparsers(dest="cmd", required=True)
    keys.add_parser("list", help="names, roles, prefixes; never secrets").set_defaults(func=keys_list)
    return top


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    func: Callable[[Client, argparse.Namespace], Any] = args.func
    client = Client(args.url, args.key, args.timeout)
    try:
        out = func(client, args)
    except UsageError as exc:
        print(f"dcopilot: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except RefusedError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_REFUSED
    except ApiError as exc:
        print(f"dcopilot: {exc}", file=sys.stderr)
        if exc.status == 401 and not args.key:
            print("dcopilot: set DCOPILOT_API_KEY or pass --key", file=sys.stderr)
        return EXIT_UNAVAILABLE if exc.status >= 500 else EXIT_REFUSED
    except UnreachableError as exc:
        print(f"dcopilot: {exc}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    try:
        print(json.dumps(out, indent=2) if args.json else out, flush=True)
    except BrokenPipeError:  # `dcopilot zones list | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())

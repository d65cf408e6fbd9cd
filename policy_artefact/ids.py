"""Names and hashes of the artefact format: family ids (``<base>`` or a site's ``<base>@<site>``), the
fixed file names, the plain-file-name rule and the sha256 that pins every file."""

from __future__ import annotations

import hashlib
import re
from typing import Any

MANIFEST = "manifest.json"
HYPERNET_FILE = "hypernet.safetensors"
CPN_FILE = "cpn.safetensors"

# A site artefact (trained on one site's calibrated scene) is the family ``<base>@<site>``.
SITE_PATTERN = "[a-z0-9-]{1,40}"
BASE_FAMILY_PATTERN = "[a-z0-9][a-z0-9_-]{0,19}"
_SITE_RE = re.compile(SITE_PATTERN)
_BASE_RE = re.compile(BASE_FAMILY_PATTERN)


def validate_site_name(site: Any) -> str:
    """``site`` if it is a valid site id (``[a-z0-9-]{1,40}``), else :class:`ValueError` saying so."""
    if not isinstance(site, str) or not _SITE_RE.fullmatch(site):
        raise ValueError(
            f"site id {site!r} is invalid: expected {SITE_PATTERN} (lower-case letters, digits, '-')"
        )
    return site


def split_family_id(family: str) -> tuple[str, str | None]:
    """``"a"`` -> ``("a", None)``; ``"a@site-x"`` -> ``("a", "site-x")``. A malformed site family id raises
    :class:`ValueError` naming the part at fault."""
    if "@" not in family:
        return family, None
    base, _, site = family.partition("@")
    if not _BASE_RE.fullmatch(base):
        raise ValueError(f"the base family {base!r} before '@' is invalid: expected {BASE_FAMILY_PATTERN}")
    return base, validate_site_name(site)


def site_family_id(base_family: str, site: str) -> str:
    """The family id ``<base>@<site>`` of a site artefact (both parts validated)."""
    family = f"{base_family}@{site}"
    split_family_id(family)
    return family


def plain_file_name(name: Any) -> bool:
    """Whether ``name`` may name a file of an artefact: plain (no folder part, no leading dot), not the
    manifest itself."""
    return (
        isinstance(name, str)
        and bool(name)
        and name not in (".", "..", MANIFEST)
        and "/" not in name
        and "\\" not in name
        and not name.startswith(".")
    )


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()

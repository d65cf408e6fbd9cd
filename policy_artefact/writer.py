"""Writing an artefact atomically: weights and extra files, then the manifest that pins their sha256, in a
temporary sibling folder that is verified like any load before it is swapped in. See FORMAT.md."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import safetensors.numpy

from policy_artefact import atomic_io
from policy_artefact.artefact import Artefact, load_artefact
from policy_artefact.errors import ArtefactError
from policy_artefact.ids import MANIFEST, plain_file_name, sha256_hex
from policy_artefact.manifest import SCHEMA_VERSION, ManifestDraft
from policy_artefact.pins import PINS_FILE, pin

# Sections the writer fills in when the caller leaves them out.
_WRITER_DEFAULTS: dict[str, Any] = {"reward_form": {}, "seeds": {}, "timings": {}, "evaluation": {}}


def library_versions(*modules: str) -> dict[str, str]:
    """``python`` and the ``__version__`` of each of ``modules`` that imports (the manifest's
    ``library_versions``). Default: numpy, safetensors and torch only when already loaded (what the
    writer itself depends on; serving never imports torch); the offline build names its own."""
    import importlib
    import platform
    import sys

    if not modules:
        modules = ("numpy", "safetensors", *(("torch",) if "torch" in sys.modules else ()))
    out = {"python": platform.python_version()}
    for mod in modules:
        with contextlib.suppress(Exception):
            out[mod] = importlib.import_module(mod).__version__
    return out


def _tensor_dict(tensors: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for k, v in tensors.items():
        if hasattr(v, "detach"):
            v = v.detach().cpu().contiguous().numpy()
        a = np.asarray(v)
        if a.dtype.kind == "f":
            a = a.astype(np.float32)
        out[str(k)] = np.ascontiguousarray(a)
    return out


def _check_filename(name: str) -> None:
    if not plain_file_name(name):
        raise ArtefactError(f"artefact file name {name!r} is not allowed", str(name))


def write_artefact(
    dest: str | os.PathLike[str],
    manifest: ManifestDraft | Mapping[str, Any],
    tensors: Mapping[str, Mapping[str, Any]],
    extra_files: Mapping[str, bytes | os.PathLike[str]] | None = None,
) -> Artefact:
    """Write an artefact atomically and return it loaded from ``dest``.

    ``manifest`` is a :class:`ManifestDraft` (or its JSON as a mapping, kept in the order given).
    ``tensors`` maps a weights file (``"hypernet"`` or ``"hypernet.safetensors"``, optional ``"cpn"``) to
    a ``name -> array/tensor`` dict. The writer fills ``schema_version``, ``created_at`` (if absent),
    ``library_versions`` (if absent), empty ``reward_form``/``seeds``/``timings``/``evaluation`` (if absent),
    ``files`` and a site block's ``scene_sha256`` (if absent; the scene file comes in ``extra_files``). The
    folder is built as a hidden temporary sibling, fsynced, verified with :func:`load_artefact`, and only
    then swapped in; on any failure ``dest`` is untouched. The new manifest's hash is then pinned in
    ``artefact-pins.json`` beside ``dest`` (:mod:`policy_artefact.pins`).
    """
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.tmp-", dir=dest.parent))
    try:
        doc = manifest.to_json() if isinstance(manifest, ManifestDraft) else dict(manifest)
        m = json.loads(json.dumps(doc))  # deep copy + proves it is JSON-serialisable
        m["schema_version"] = SCHEMA_VERSION
        m.setdefault("created_at", datetime.now(UTC).isoformat(timespec="seconds"))
        m.setdefault("library_versions", library_versions())
        for k, v in _WRITER_DEFAULTS.items():
            m.setdefault(k, v)
        files: dict[str, str] = {}
        for key, tdict in tensors.items():
            fname = key if key.endswith(".safetensors") else f"{key}.safetensors"
            _check_filename(fname)
            data = safetensors.numpy.save(_tensor_dict(tdict))
            atomic_io.write_synced(tmp / fname, data)
            files[fname] = sha256_hex(data)
        for fname, content in (extra_files or {}).items():
            _check_filename(fname)
            if fname in files:
                raise ArtefactError(f"extra file {fname} clashes with a weights file", fname)
            data = content if isinstance(content, bytes) else Path(content).read_bytes()
            atomic_io.write_synced(tmp / fname, data)
            files[fname] = sha256_hex(data)
        m["files"] = files
        site = m.get("site")
        if isinstance(site, dict) and site.get("scene_file") in files:
            site.setdefault("scene_sha256", files[site["scene_file"]])
        atomic_io.write_synced(tmp / MANIFEST, (json.dumps(m, indent=2) + "\n").encode())
        atomic_io.fsync_dir(tmp)
        load_artefact(tmp)  # never swap in something the service would refuse
        atomic_io.swap_into_place(tmp, dest)
        atomic_io.fsync_dir(dest.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    art = load_artefact(dest)
    pin(dest.parent / PINS_FILE, {dest.name: art.version_hash})  # what we wrote is what we trust
    return art

"""Which files mg wrote: a ledger of each output's SHA-256 and the command that wrote it, so that a later run of the
same command may replace its own output and nothing else (mgcore.base.validate.check_output_file asks it).

mg recognises its own BVH output by content, not by a marker inside the file: a comment or an extra token in a BVH
header breaks strict readers (PyMO's tokenizer stops at the first unknown token after HIERARCHY, three.js logs an
error), and a marker would survive the user's edits, while a changed file is the user's. The ledger lives in the
cache folder ($MG_CACHE_DIR, else the user cache folder) as `outputs.json`; losing it (`mg cache clear`, another
machine, another $MG_CACHE_DIR) only means `--force` is needed once: it errs on the side of keeping the file.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

LEDGER_NAME = "outputs.json"
LEDGER_MAX = 5000  # entries kept, newest last: a ledger is a few hundred kB at most


def ledger_path() -> Path:
    """`$MG_CACHE_DIR/outputs.json`, else the user cache folder's (beside the distance cache)."""
    env = os.environ.get("MG_CACHE_DIR")
    if env:
        return Path(env) / LEDGER_NAME
    import platformdirs

    return Path(platformdirs.user_cache_dir("mg", appauthor=False)) / LEDGER_NAME


def file_sha256(path: str | os.PathLike) -> str | None:
    """The SHA-256 of a file's bytes, or None when it cannot be read."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            while chunk := f.read(1 << 20):
                h.update(chunk)
    except OSError:
        return None
    return h.hexdigest()


def _read() -> dict[str, str]:
    try:
        data = json.loads(ledger_path().read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    entries = data.get("outputs") if isinstance(data, dict) else None
    return {k: v for k, v in entries.items() if isinstance(k, str) and isinstance(v, str)} \
        if isinstance(entries, dict) else {}


def written_by(path: str | os.PathLike) -> str | None:
    """The mg command ("walk", "path", "synth", ...) whose output `path` is, byte for byte; None if mg did not write
    it (or it changed since)."""
    sha = file_sha256(path)
    return _read().get(sha) if sha else None


def remember(paths, command: str) -> None:
    """Note that `command` wrote `paths` (after they are complete). Best effort: an unwritable cache folder only
    means the next run asks for --force."""
    from mgcore.base.atomic import atomic_write_text

    entries = _read()
    for p in [paths] if isinstance(paths, (str, os.PathLike)) else paths:
        sha = file_sha256(p)
        if sha:
            entries.pop(sha, None)
            entries[sha] = command
    if len(entries) > LEDGER_MAX:
        entries = dict(list(entries.items())[-LEDGER_MAX:])
    try:
        atomic_write_text(ledger_path(), json.dumps({"format": 1, "outputs": entries}) + "\n")
    except OSError:
        pass

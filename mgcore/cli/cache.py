"""`mg cache [--json]` and `mg cache clear`: what the distance-database cache holds, and emptying it.

The cache (mgcore.database.cache) names every file `PREFIX-KEY.EXT` (`db-KEY.bin` + `db-KEY.json`, `folder-KEY.json`,
...), with KEY a hex digest; the files of one key are one entry. Metadata is read from the entry's JSON generically
(whatever fields it has: data folder, fps, window, frames, created), so new kinds of entries are listed too.
Only files named like this are listed or removed: `--cache` pointed at a folder of your own never loses a file.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path

from mgcore.cli.common import print_json
from mgcore.cli.options import add_command

_ENTRY = re.compile(r"^(?P<kind>[a-z]+)-(?P<key>[0-9a-f]{16,})(?P<ext>\.[A-Za-z0-9]+)?$")
# atomic writes leave `.NAME.XXXX.tmp` only when killed mid-write
_TEMP = re.compile(r"^\.(?P<kind>[a-z]+)-(?P<key>[0-9a-f]{16,})[^/]*\.tmp$")
_KIND_NAMES = {"db": "database", "folder": "folder manifest"}


def register(sub) -> None:
    p = add_command(sub, "cache", help="list the cached distance databases (sizes, what made them), or clear them",
                    options=(), run=run, description="""
        List every entry of the distance-database cache with its size and what made it (data folder, clips, fps,
        window, frames, storage, when), or `mg cache clear` to delete them. Only files the cache wrote are
        touched.""")
    p.add_argument("action", nargs="?", choices=("list", "clear"), default="list",
                   help="list (default) or clear")
    p.add_argument("--cache", default=None, metavar="DIR",
                   help="cache folder (default: $MG_CACHE_DIR, else the user cache dir)")
    p.add_argument("--json", action="store_true",
                   help="print JSON: path, entries (key, kind, bytes, files, complete and the entry's metadata), "
                   "bytes; for clear: removed, bytes")


def _source(clip_files: list) -> str | None:
    """The folder the clips came from (their common folder)."""
    try:
        return os.path.commonpath([str(Path(f).parent) for f in clip_files]) if clip_files else None
    except ValueError:
        return None


def _describe(meta: dict) -> dict:
    """The fields of an entry's JSON that say what made it, whatever kind it is (missing ones left out)."""
    params = meta.get("params") if isinstance(meta.get("params"), dict) else {}
    clips = meta.get("clip_files") if isinstance(meta.get("clip_files"), list) else []
    out = {
        "source": _source(clips),
        "clips": len(clips) or None,
        "fps": params.get("fps", meta.get("fps")),
        "window": meta.get("window", params.get("window")),
        "weights": meta.get("weights", params.get("weights")),
        "frames": meta.get("n_frames"),
        "mode": meta.get("mode"),
        "group": meta.get("group_id"),
        "groups": len(meta["keys"]) if isinstance(meta.get("keys"), list) else None,
        "build_s": meta.get("seconds"),
        "created": meta.get("created"),
        "format": meta.get("format"),
    }
    return {k: v for k, v in out.items() if v is not None}


def scan(root: Path) -> tuple[list[dict], list[Path]]:
    """(entries, their files) of the cache folder `root`; entries sorted largest first."""
    entries: dict[tuple[str, str], dict] = {}
    files: list[Path] = []
    if not root.is_dir():
        return [], []
    for path in root.iterdir():
        m = _ENTRY.match(path.name) or _TEMP.match(path.name)
        if m is None or not path.is_file():
            continue
        files.append(path)
        temp = path.name.startswith(".")
        ident = (m["kind"], m["key"]) if not temp else ("temp", path.name)
        e = entries.setdefault(ident, {"key": m["key"], "kind": "unfinished write" if temp else
                                       _KIND_NAMES.get(m["kind"], m["kind"]), "bytes": 0, "files": []})
        e["bytes"] += path.stat().st_size
        e["files"].append(path.name)
        if not temp and path.suffix == ".json":
            try:
                meta = json.loads(path.read_text())
                e.update(_describe(meta) if isinstance(meta, dict) else {})
                e["_manifest"] = meta
            except (OSError, ValueError):
                e["unreadable"] = True
    by_key = {e["key"]: e for (kind, _), e in entries.items() if kind != "folder" and kind != "temp"}
    out = []
    for e in entries.values():
        meta = e.get("_manifest")
        # An entry that only lists other entries' keys (a folder manifest) came from what made those.
        for key in (meta.get("keys") or []) if isinstance(meta, dict) and isinstance(meta.get("keys"), list) else []:
            ref = by_key.get(key)
            if ref is not None and isinstance(ref.get("_manifest"), dict):
                for field in ("source", "fps", "window"):
                    if field in ref and field not in e:
                        e[field] = ref[field]
    for e in entries.values():
        meta = e.pop("_manifest", None)
        data = meta.get("data") if isinstance(meta, dict) else None
        e["complete"] = (e["kind"] != "unfinished write" and not e.get("unreadable")
                         and any(f.endswith(".json") for f in e["files"])
                         and (not isinstance(data, str) or data in e["files"]))
        e["files"].sort()
        out.append(e)
    out.sort(key=lambda e: (-e["bytes"], e["key"]))
    return out, files


def _size(n: float) -> str:
    from mgcore.base.validate import format_bytes

    return format_bytes(n)


def run(args: argparse.Namespace) -> int:
    from mgcore.database.cache import cache_root

    root = cache_root(args.cache)
    entries, files = scan(root)
    total = sum(e["bytes"] for e in entries)
    if args.action == "clear":
        removed = 0
        for path in files:
            try:
                path.unlink()
                removed += 1
            except FileNotFoundError:
                pass
            except OSError as exc:
                print(f"mg cache: cannot remove {path}: {exc.strerror or exc}", file=sys.stderr)
        if args.json:
            print_json({"path": str(root), "removed": len(entries), "files": removed, "bytes": total})
        else:
            print(f"removed {len(entries)} entries ({removed} files, {_size(total)}) from {root}")
        return 0
    if args.json:
        print_json({"path": str(root), "entries": entries, "bytes": total})
        return 0
    if not entries:
        print(f"cache {root}: empty")
        return 0
    for e in entries:
        what = ", ".join(f"{k} {e[k]}" for k in ("clips", "frames", "fps", "window", "mode", "groups") if k in e)
        flag = "" if e["complete"] else " [incomplete]"
        print(f"{_size(e['bytes']):>10}  {e['kind']} {e['key'][:12]}{flag}  {e.get('source', '')}"
              + (f"  ({what})" if what else "") + (f"  {e['created']}" if "created" in e else ""))
    print(f"{len(entries)} entries, {_size(total)} in {root}; `mg cache clear` removes them")
    return 0

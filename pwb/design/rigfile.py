"""Rig files for the designer: flatten ``extends`` chains, apply overrides, write TOML.

Stage: design, inputs and outputs. A layout under study is a base rig plus overrides
(``{"ceiling_lights": {"positions": [...]}}``); the units of work carry the flattened
table (plain data, so that any engine, Ray's included, can ship it) and each worker
validates it with :func:`pwb.rig.load_rig`. Written rig files hold only keys the rig loader
knows, and ``extends`` their base so that ``pwb run`` and every benchmark read them as
they read ``scenes/rigs/ring12.toml``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import tomllib
from functools import lru_cache
from pathlib import Path

from pwb.errors import ConfigError
from pwb.recording import atomic_write_bytes


def read_flat(path: str | Path, _depth: int = 0) -> dict:
    """The rig file's tables with its ``extends`` chain merged in (what ``load_rig`` reads).

    Raises
    ------
    ConfigError
        Missing file, bad TOML or an ``extends`` that cannot be followed.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(path, "<file>", "does not exist",
                          "pass a rig file such as scenes/rigs/reference.toml")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(path, "<syntax>", f"is not valid TOML ({e})",
                          "fix the syntax at the position given") from None
    base = data.pop("extends", None)
    if base is None:
        return data
    if _depth > 8:
        raise ConfigError(path, "extends", "chain is longer than 8 files (a cycle?)",
                          "point extends at a rig that does not extend this one")
    return merge(read_flat(path.parent / str(base), _depth + 1), data)


def merge(base: dict, over: dict) -> dict:
    """Tables of ``over`` merged into ``base`` (recursively); ``base`` is not changed."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(round(v, 6))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to a rig file")


def dumps(data: dict, header: str = "") -> str:
    """TOML text of a rig table: top-level keys, then one ``[table]`` per dict."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    for k, v in data.items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {_value(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{k}]")
            for kk, vv in v.items():
                if isinstance(vv, list) and vv and isinstance(vv[0], list) and len(vv) > 3:
                    lines.append(f"{kk} = [")
                    lines.extend(f"    {_value(x)}," for x in vv)
                    lines.append("]")
                else:
                    lines.append(f"{kk} = {_value(vv)}")
    return "\n".join(lines) + "\n"


def digest(data: dict) -> str:
    """A short content hash of a flattened rig table (names calibration caches, trials)."""
    blob = json.dumps(data, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:12]


@lru_cache(maxsize=64)
def _load_cached(text: str):
    from pwb.rig import load_rig

    fd, tmp = tempfile.mkstemp(prefix="pwb-design-rig-", suffix=".toml")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        return load_rig(tmp)
    finally:
        os.unlink(tmp)


def rig_from_flat(data: dict):
    """Validate a flattened rig table with :func:`pwb.rig.load_rig`; cached per content."""
    return _load_cached(dumps(data))


def write_rig(path: str | Path, base_path: str | Path, overrides: dict, *, name: str,
              header: str = "") -> Path:
    """Write a rig file that ``extends`` ``base_path`` (relative to ``path``) and sets
    ``overrides``; checked by loading it back.

    Returns
    -------
    Path
        The file written (atomically).
    """
    from pwb.rig import load_rig

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rel = os.path.relpath(Path(base_path).resolve(), path.parent.resolve())
    data = {"extends": rel, "name": name, **overrides}
    atomic_write_bytes(path, dumps(data, header).encode())
    load_rig(path)
    return path

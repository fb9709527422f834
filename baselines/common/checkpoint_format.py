"""Checkpoint files that are data, not code: one ``.npz`` of arrays plus a JSON tree, read with
``allow_pickle=False``.

A run folder can come from someone else (a colleague's ``runs/small``, a paper's artefacts), and
``pickle.load`` on its checkpoint would run whatever the file carries before any check could look
at it. Here a checkpoint is a tree of plain values (dict with str keys, list, str, int, float,
bool, None), numpy arrays and numpy scalars; arrays are stored as ``.npz`` members and the tree as
a JSON member. Loading builds only those types: nothing in the file names a class or a function.
Each trainer turns its own state into such a tree and back (``to_tree`` / ``from_tree``), building
its objects from its own trusted config.

The file carries ``format`` and ``version``; a checkpoint of the pickled kind written before
(``checkpoint.pkl``) is refused with :data:`OLD_PICKLE_MESSAGE` and never opened.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.core.checkpoint import atomic_write_bytes

FORMAT = "chase_escape.core.checkpoint"
VERSION = 1
CHECKPOINT = "checkpoint.npz"
#: the name pickled checkpoints had (chase_escape <= 0.1.0); they are refused, never unpickled
OLD_CHECKPOINT = "checkpoint.pkl"
OLD_PICKLE_MESSAGE = (
    "{path}: a pickled checkpoint from an older chase_escape; this version never unpickles a run folder's "
    "files (loading a pickle runs code from the file). Finish that run with the version that wrote it "
    "(pip install chase_escape==0.1.0), or start it again with this one in another --out"
)
_TREE = "__tree__"


class CheckpointError(ValueError):
    """A file that is not a checkpoint of this format (the message names the file and the fault)."""


def encode(tree: Any) -> bytes:
    """``tree`` as the bytes of one ``.npz`` (arrays as members, the rest as JSON)."""
    arrays: dict[str, Any] = {}  # numeric arrays (Any: np.savez's **kwds would also match allow_pickle)
    body = {"format": FORMAT, "version": VERSION, "state": _pack(tree, arrays)}
    buf = io.BytesIO()
    text = json.dumps(body, allow_nan=True).encode()
    head: dict[str, Any] = {_TREE: np.frombuffer(text, dtype=np.uint8)}
    np.savez(buf, **head, **arrays)
    return buf.getvalue()


def decode(data: bytes, name: str = "checkpoint") -> Any:
    """The tree of :func:`encode`'s bytes; a :class:`CheckpointError` for anything else."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            members = {k: npz[k] for k in npz.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise CheckpointError(f"{name}: not a readable checkpoint ({exc})") from None
    if _TREE not in members:
        raise CheckpointError(f"{name}: not a chase_escape checkpoint (no {_TREE} member)")
    try:
        body = json.loads(members.pop(_TREE).tobytes())
    except (ValueError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{name}: damaged checkpoint ({exc})") from None
    if not isinstance(body, dict) or body.get("format") != FORMAT:
        raise CheckpointError(f"{name}: not a chase_escape checkpoint")
    if body.get("version") != VERSION:
        raise CheckpointError(
            f"{name}: checkpoint format version {body.get('version')!r}; this chase_escape reads version {VERSION}"
        )
    return _unpack(body["state"], members, name)


def save(path: str | Path, tree: Any) -> None:
    """Write ``tree`` to ``path`` atomically."""
    atomic_write_bytes(path, encode(tree))


def load(path: str | Path) -> Any:
    path = Path(path)
    return decode(path.read_bytes(), str(path))


def has_checkpoint(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` holds a trainer checkpoint, of this format or the refused pickled one
    (resuming the latter gives the message that says what to do)."""
    return (Path(run_dir) / CHECKPOINT).exists() or (Path(run_dir) / OLD_CHECKPOINT).exists()


def _pack(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if value is None or isinstance(value, (bool, str)) or type(value) in (int, float):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            raise TypeError(f"checkpoint: arrays must be numeric, got dtype {value.dtype}")
        key = f"a{len(arrays)}"
        arrays[key] = value
        return {"__array__": key}
    if isinstance(value, np.generic):  # a numpy scalar keeps its dtype (float32 prints differently)
        if value.dtype.kind not in "biuf":
            raise TypeError(f"checkpoint: numpy scalars must be numeric, got {value.dtype}")
        return {"__scalar__": value.dtype.str, "value": value.item()}
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError(f"checkpoint: dict keys must be strings, got {list(value)[:5]}")
        if any(k.startswith("__") for k in value):
            raise TypeError("checkpoint: dict keys may not start with '__'")
        return {k: _pack(v, arrays) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_pack(v, arrays) for v in value]
    if isinstance(value, int):  # a subclass (an IntEnum, say): its plain value
        return int(value)
    if isinstance(value, float):
        return float(value)
    raise TypeError(f"checkpoint: cannot store a {type(value).__name__} (plain data and numeric arrays only)")


def _unpack(value: Any, arrays: dict[str, np.ndarray], name: str) -> Any:
    if isinstance(value, list):
        return [_unpack(v, arrays, name) for v in value]
    if not isinstance(value, dict):
        return value
    if "__array__" in value:
        key = value["__array__"]
        if key not in arrays:
            raise CheckpointError(f"{name}: damaged checkpoint (array {key!r} missing)")
        return arrays[key]
    if "__scalar__" in value:
        dtype = np.dtype(value["__scalar__"])
        if dtype.kind not in "biuf":
            raise CheckpointError(f"{name}: damaged checkpoint (scalar of dtype {dtype})")
        return dtype.type(value["value"])
    return {k: _unpack(v, arrays, name) for k, v in value.items()}


__all__ = ["CHECKPOINT", "OLD_CHECKPOINT", "CheckpointError", "decode", "encode", "has_checkpoint", "load", "save"]

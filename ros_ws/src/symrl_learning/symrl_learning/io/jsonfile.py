"""Strict JSON files: atomic writing, refusing reading. No ROS.

Writing is atomic (temporary file in the same folder, fsync, os.replace, then
the folder fsync'd), so a reader sees the old file or the new one, never a
torn one. Reading refuses NaN/Infinity, duplicate keys and oversized files,
and every problem is an ``ArtifactError`` (a ValueError) naming the file and
the field.
"""

from __future__ import annotations

import json
import os
import tempfile

from symrl_common.numbers import int_or_inf

MAX_FILE_BYTES = 64 * 1024 * 1024


class ArtifactError(ValueError):
    """An artifact file is unreadable or malformed; names the file and the field."""

    def __init__(self, path, field: str, problem: str):
        super().__init__(f"{path}: {field}: {problem}")
        self.path = str(path)
        self.field = field
        self.problem = problem


def write_text_atomic(path, text: str) -> None:
    """Write text to path atomically (tmp file in the same folder, fsync, replace)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def write_json_atomic(path, data) -> None:
    """Write data as JSON (no NaN/Infinity) to path atomically."""
    write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def _refuse_constant(name):
    raise ValueError(f"{name} is not a JSON number")


def _no_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def read_json(path) -> object:
    """Strict JSON of a file: no NaN/Infinity, no duplicate keys, bounded size; an integer no double holds is
    +-inf (symrl_common/numbers.py), for the field checks to refuse."""
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ArtifactError(path, "<file>", f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ArtifactError(path, "<file>", f"larger than {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
        return json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_no_duplicates,
                          parse_int=lambda digits: int_or_inf(int(digits)))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ArtifactError(path, "<json>", f"not valid JSON: {exc}") from None

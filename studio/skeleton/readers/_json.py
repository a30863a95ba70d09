"""Strict JSON loading for the JSON readers (private)."""

from __future__ import annotations

import json
from typing import Any

from studio.errors import RecordingFormatError
from studio.skeleton.readers._common import decode_text


class NonFinite(str):
    """Stands for a ``NaN``/``Infinity`` literal (Python's json accepts them, JSON does not).

    Returned by the decoder in place of the float so that the type checks, which only let
    ``int``/``float`` through, reject it with the field's path.
    """


def load_json(data: bytes, path: str) -> Any:
    """Decode JSON, naming line and column of a syntax error."""
    text = decode_text(data, path)
    try:
        return json.loads(text, parse_constant=NonFinite)
    except json.JSONDecodeError as exc:
        raise RecordingFormatError(
            path, f"invalid JSON: {exc.msg} (column {exc.colno})", line=exc.lineno
        ) from None
    except RecursionError:
        raise RecordingFormatError(path, "invalid JSON: nested too deeply") from None


def is_number(value: object) -> bool:
    """True for JSON numbers (``bool`` is an ``int`` subclass in Python but not a number here)."""
    return type(value) is float or type(value) is int


def describe(value: object) -> str:
    """Short description of a JSON value for messages."""
    if isinstance(value, NonFinite):
        return str(value)
    if isinstance(value, str):
        return f"the string {value[:30]!r}"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    text = repr(value)
    return text if len(text) <= 30 else text[:27] + "..."

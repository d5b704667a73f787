"""Reading the results' JSON documents (bifurcation, transition and critical-curve graphs)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def read_json(text_or_path: str | Path, error: type[Exception]) -> dict:
    """The parsed document from JSON text (starting with ``{``) or a file path.

    An unreadable file or invalid JSON raises ``error`` with the cause
    ("cannot read ...", "not valid JSON: ...").
    """
    src = str(text_or_path)
    if not src.lstrip().startswith("{"):
        try:
            src = Path(src).read_text()
        except OSError as err:
            raise error(f"cannot read {text_or_path}: {err}") from None
    try:
        return json.loads(src)
    except json.JSONDecodeError as err:
        raise error(f"not valid JSON: {err}") from None


def plain(obj):
    """numpy scalars and arrays to Python; non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj

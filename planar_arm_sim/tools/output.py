"""What the commands print: JSON with the CLI's conventions (numpy arrays as lists, no NaN)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    raise TypeError(f'not JSON serializable: {type(obj).__name__}')


def dump_json(obj: Any) -> str:
    """``obj`` as indented JSON; numpy values as Python ones; a NaN is an error, not output."""
    return json.dumps(obj, default=_json_default, indent=2, allow_nan=False)


def validation_dict(result) -> dict[str, Any]:
    """Return a validation result as the JSON ``planar_arm validate --json`` prints."""
    out = result.to_dict()
    for key in ('equilibria', 'equilibria_search'):
        if out.get(key) is None:
            out.pop(key, None)
    return out

"""How a subcommand prints its summary: an aligned ``key  value`` table, or one JSON object."""

from collections.abc import Mapping
import json
import math
from typing import Any


def print_summary(summary: Mapping[str, Any], as_json: bool) -> None:
    """Print ``summary`` as one JSON object (``as_json``) or one aligned line per key."""
    if as_json:
        print(json.dumps(summary))
        return
    width = max((len(key) for key in summary), default=0)
    for key, value in summary.items():
        print(f'{key:<{width}}  {value}')


def json_safe(value: Any) -> Any:
    """Return ``value`` with every non-finite float (in dicts, lists, tuples) made None.

    JSON has no NaN or infinity: a metric that could not be computed is written as null.
    """
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value

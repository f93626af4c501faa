"""How a subcommand prints its summary: an aligned ``key  value`` table, or one JSON object."""

from collections.abc import Mapping
import json
from typing import Any


def print_summary(summary: Mapping[str, Any], as_json: bool) -> None:
    """Print ``summary`` as one JSON object (``as_json``) or one aligned line per key."""
    if as_json:
        print(json.dumps(summary))
        return
    width = max((len(key) for key in summary), default=0)
    for key, value in summary.items():
        print(f'{key:<{width}}  {value}')

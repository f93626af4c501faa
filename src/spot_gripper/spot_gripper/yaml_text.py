"""Edit values in a YAML parameter file's text, keeping its comments and layout.

The project's parameter files are block-style YAML with a comment on most lines. A tool that
writes a changed copy (``identify --plant-out``, ``tune --out``) replaces the values on their
own lines, so the copy reads like the original: the same keys, comments and node key.
"""

from collections.abc import Mapping, Sequence
from typing import Any

from spot_gripper.config import ConfigError


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_scalar(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(float(value))
    return str(value)


def replace_values(text: str, section: Sequence[str], values: Mapping[str, Any],
                   where: str = '') -> str:
    """Return ``text`` with the keys ``values`` of the block ``section`` set to new values.

    ``section`` is the path of nested block keys from anywhere in the file (e.g.
    ``('left_proximal', 'pid')``): the first block key of each name, each inside the previous.
    Each value line keeps its comment, in the same column where there is room. Raises
    :class:`ConfigError` naming the keys not found.
    """
    lines = text.splitlines(keepends=True)
    depth = 0              # how many of the section's keys we are inside
    indents: list[int] = []
    replaced = set()
    for index, line in enumerate(lines):
        stripped = line.lstrip(' ')
        indent = len(line) - len(stripped)
        if not stripped.strip() or stripped.startswith('#') or ':' not in stripped:
            continue
        while indents and indent <= indents[-1]:
            indents.pop()
            depth -= 1
        key = stripped.split(':', 1)[0].strip()
        if depth < len(section) and key == section[depth] and (
                stripped.rstrip().endswith(':') or stripped.split(':', 1)[1].lstrip()
                .startswith('#')):
            indents.append(indent)
            depth += 1
            continue
        if depth == len(section) and key in values and key not in replaced:
            body = f'{" " * indent}{key}: {_scalar(values[key])}'
            if '#' in line:
                column = line.index('#')
                body = body.ljust(column) if len(body) < column else body + '  '
                lines[index] = body + line[column:]
            else:
                lines[index] = body + '\n'
            replaced.add(key)
    missing = sorted(set(values) - replaced)
    if missing:
        raise ConfigError(f'{where or "the file"}: no key(s) {missing} in the block '
                          f'{".".join(section)} to replace')
    return ''.join(lines)

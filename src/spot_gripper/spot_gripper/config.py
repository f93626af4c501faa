"""Finding, loading and validating the workspace's parameter files.

Parameter files live in the workspace's ``config/`` and are installed to
``share/spot_gripper/config``. They are written in the ROS form
``/**: {ros__parameters: {...}}`` (the wildcard: the file applies to its node under any name
and in any namespace, e.g. ``-r __ns:=/lab`` or ``-r __node:=jc_left``), so the same file
serves ``--params-file`` and the core; :func:`node_parameters` also reads files keyed by a
node name.
Validation errors are :class:`ConfigError` and always name the offending key path.
"""

from collections.abc import Mapping
import os
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A parameter file or parameter dictionary is missing a key or has a bad value."""


def config_dir() -> Path:
    """Return the directory holding the workspace's parameter files.

    Looked up in order: ``$SPOT_GRIPPER_CONFIG``; the source tree's ``config/`` when running
    from a checkout; ``share/spot_gripper/config`` under each prefix of ``$AMENT_PREFIX_PATH``
    (a sourced colcon install).
    """
    override = os.environ.get('SPOT_GRIPPER_CONFIG')
    if override:
        return Path(override)
    # A source checkout (or a --symlink-install build, which runs from the sources) uses the
    # workspace's config/ directly, so a file added there needs no rebuild.
    source_tree = Path(__file__).resolve().parents[3] / 'config'
    if source_tree.is_dir():
        return source_tree
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix) / 'share' / 'spot_gripper' / 'config'
        if prefix and candidate.is_dir():
            return candidate
    raise ConfigError(
        'cannot find the config directory: set SPOT_GRIPPER_CONFIG or source install/setup.bash'
    )


def config_path(name: str) -> Path:
    """Return the path of the parameter file ``name`` (e.g. ``'geometry.yaml'``)."""
    path = config_dir() / name
    if not path.is_file():
        raise ConfigError(f'no parameter file {name!r} in {config_dir()}')
    return path


def load_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """Load a YAML mapping from ``path``; raise :class:`ConfigError` if it is not one."""
    path = Path(path)
    try:
        with path.open(encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as error:
        raise ConfigError(f'cannot read {path}: {error.strerror}') from error
    except yaml.YAMLError as error:
        raise ConfigError(f'{path} is not valid YAML: {error}') from error
    if not isinstance(document, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level')
    return document


def node_parameters(document: Mapping[str, Any], node_name: str, source: str = '') -> dict:
    """Return the ``ros__parameters`` of ``node_name`` from a loaded parameter file.

    Accepts ``node_name:``, ``/node_name:`` and the ``/**:`` wildcard, as ``--params-file``
    does; the node's own section overrides the wildcard.
    """
    where = f'{source}: ' if source else ''
    merged: dict[str, Any] = {}
    found = False
    for key in ('/**', node_name, '/' + node_name):
        if key in document:
            section = document[key]
            if not isinstance(section, Mapping) or 'ros__parameters' not in section:
                raise ConfigError(f'{where}{key}: expected a "ros__parameters" mapping')
            params = section['ros__parameters']
            if not isinstance(params, Mapping):
                raise ConfigError(f'{where}{key}.ros__parameters: expected a mapping')
            merged = _deep_merge(merged, params)
            found = True
    if not found:
        raise ConfigError(f'{where}no section for node {node_name!r}')
    return merged


def _deep_merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def flatten(params: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Flatten nested parameters to ROS dotted names: ``{'a': {'b': 1}} -> {'a.b': 1}``."""
    flat: dict[str, Any] = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def require(params: Mapping[str, Any], key: str, kind: type | tuple[type, ...],
            where: str = '') -> Any:
    """Return ``params[key]`` checked against ``kind``; raise :class:`ConfigError` naming it.

    ``float`` accepts ints too (YAML writes ``1`` for ``1.0``); ``bool`` is never a number.
    """
    name = f'{where}.{key}' if where else key
    if key not in params:
        raise ConfigError(f'missing key {name!r}')
    value = params[key]
    if not _is_kind(value, kind):
        expected = kind.__name__ if isinstance(kind, type) else ' or '.join(
            k.__name__ for k in kind)
        raise ConfigError(f'key {name!r} must be {expected}, got {value!r}')
    return float(value) if kind is float else value


def _is_kind(value: Any, kind: type | tuple[type, ...]) -> bool:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(value, bool):
        return bool in kinds
    if float in kinds and isinstance(value, int):
        return True
    return isinstance(value, kinds)


def reject_unknown(params: Mapping[str, Any], allowed: set[str] | frozenset[str],
                   where: str = '') -> None:
    """Raise :class:`ConfigError` naming every key of ``params`` not in ``allowed``."""
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        names = ', '.join(f'{where}.{k}' if where else k for k in unknown)
        raise ConfigError(f'unknown key(s) {names}; allowed: {sorted(allowed)}')

"""Finding, loading and validating the workspace's parameter files.

Parameter files live in the workspace's ``config/`` and are installed to
``share/spot_gripper/config``. They are written in the ROS form
``/**: {ros__parameters: {...}}`` (the wildcard: the file applies to its node under any name
and in any namespace, e.g. ``-r __ns:=/lab`` or ``-r __node:=jc_left``), so the same file
serves ``--params-file`` and the core. A node reads such a file through rcl; the project's
tools (the pre-read of every node's start-up, simulate, l1-check, tune, the mock's bank file)
read it here, the way rcl does, so a node and a tool given one file run the same values:

- :func:`load_yaml` / :func:`parse_yaml` read YAML as rcl's parser (rcl_yaml_param_parser)
  does, within bounds, so a bad file fails at once with one line: a file of more than
  :data:`MAX_YAML_BYTES`, nested deeper than :data:`MAX_YAML_DEPTH` or holding more than
  :data:`MAX_YAML_VALUES` values is refused before it is built; aliases (``*name``) are
  refused, as rcl refuses them (no alias bomb expands); a plain scalar is typed by rcl's rules
  (:func:`rcl_scalar`), a quoted one or one tagged ``!!str`` is a string, another tag is
  refused; a key given twice in one mapping is refused (rcl would merge the two, PyYAML keep
  the last); a key with no value is refused, as rcl refuses it.
- :func:`node_parameters` gives a node's parameters with rcl's precedence between sections
  (``/**:``, the node's own name, nested namespaces, the ``/*`` and ``/**`` wildcards).

Validation errors are :class:`ConfigError` and always name the offending key path.
"""

from collections.abc import Mapping
import math
import os
from pathlib import Path
import re
import sys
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


#: The largest parameter file read, bytes (the shipped files are a few kB; rcl has no limit,
#: but a file this size is a mistake, and reading it must not take minutes).
MAX_YAML_BYTES = 1 << 20
#: The deepest nesting of mappings and sequences read (a parameter file needs fewer than 10).
MAX_YAML_DEPTH = 32
#: The most values (scalars, mappings and sequences) one file may hold.
MAX_YAML_VALUES = 100_000
#: The key under a node name that holds its parameters.
PARAMETERS_KEY = 'ros__parameters'

# libyaml's parser (PyYAML's C extension) where installed; the values are built here.
_Parser: Any = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_STRING_TAG = 'tag:yaml.org,2002:str'
_TRUE = frozenset('y Y yes Yes YES true True TRUE on On ON'.split())
_FALSE = frozenset('n N no No NO false False FALSE off Off OFF'.split())
_SPECIAL_FLOATS = {f'{sign}.{word}': value for word, value in (
    ('inf', math.inf), ('Inf', math.inf), ('INF', math.inf)) for sign in ('', '+')}
_SPECIAL_FLOATS.update({f'-.{word}': -math.inf for word in ('inf', 'Inf', 'INF')})
_SPECIAL_FLOATS.update({f'.{word}': math.nan for word in ('nan', 'NaN', 'NAN')})
# What C's strtoll (base 0) and strtod read in full (rcl types a scalar with them).
_INTEGER = re.compile(r'([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_FLOAT = re.compile(r'[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?'
                    r'|inf(?:inity)?|nan)', re.IGNORECASE)
_INT64 = 1 << 63


def rcl_scalar(text: str) -> bool | int | float | str:
    """Return a plain YAML scalar as rcl types it: bool, int, float, else the string.

    rcl (``get_value`` of rcl_yaml_param_parser) tries, in order: the words it reads as
    booleans (``true``, ``yes``, ``on``, ``y`` and their false forms, in the cases it lists);
    an integer as C's ``strtoll`` with base 0 reads it whole (``0x1f`` hex, ``017`` octal) and
    within int64; a float as ``strtod`` reads it whole, without overflow (``1e-3``, ``5.``,
    ``inf``, and YAML's ``.inf``/``.nan``); else a string. PyYAML differs (``1e-3`` and ``y``
    are strings there, ``1_000`` and ``1:30`` numbers), so its typing is not used.
    """
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    match = _INTEGER.fullmatch(text)
    if match:
        sign, digits = match.groups()
        base = 16 if digits[:2] in ('0x', '0X') else 8 if digits[:1] == '0' else 10
        integer = int(digits, base) * (-1 if sign == '-' else 1)
        if -_INT64 <= integer < _INT64:
            return integer
    if text in _SPECIAL_FLOATS:
        return _SPECIAL_FLOATS[text]
    if _FLOAT.fullmatch(text):
        value = float(text)
        overflow = math.isinf(value) and 'inf' not in text.lower()
        mantissa = re.split('[eE]', text)[0]
        underflow = abs(value) < sys.float_info.min and any(c in mantissa for c in '123456789')
        if not (overflow or underflow):  # strtod's ERANGE: rcl keeps the text
            return value
    return text


class _Builder:
    """Builds the value of one YAML text from its parser events, within bounds, as rcl reads it.

    With ``rcl`` false it only checks the bounds (aliases, depth, values) and builds nothing.
    """

    def __init__(self, parser: Any, source: str, rcl: bool = True) -> None:
        self.parser = parser
        self.source = source
        self.rcl = rcl
        self.values = 0

    def fail(self, event: Any, reason: str) -> ConfigError:
        return ConfigError(f'{self.source}, line {event.start_mark.line + 1}: {reason}')

    def document(self) -> Any:
        parser = self.parser
        parser.get_event()  # stream start
        if parser.check_event(yaml.StreamEndEvent):
            return None
        parser.get_event()  # document start
        value = self.value(parser.get_event(), 1, top=True)
        parser.get_event()  # document end
        if not parser.check_event(yaml.StreamEndEvent):
            raise self.fail(parser.peek_event(), 'a parameter file holds one YAML document')
        return value

    def value(self, event: Any, depth: int, top: bool = False) -> Any:
        self.values += 1
        if self.values > MAX_YAML_VALUES:
            raise self.fail(event, f'more than {MAX_YAML_VALUES} values')
        if isinstance(event, yaml.AliasEvent):
            raise self.fail(event, f'YAML aliases (*{event.anchor}) are not read, as rcl does '
                            'not read them: write the value out')
        if isinstance(event, yaml.ScalarEvent):
            return self.scalar(event, top)
        if getattr(event, 'tag', None) not in (None, '!'):
            raise self.fail(event, f'tag {event.tag} is not read (rcl ignores tags)')
        if depth > MAX_YAML_DEPTH:
            raise self.fail(event, f'nested more than {MAX_YAML_DEPTH} deep')
        if isinstance(event, yaml.SequenceStartEvent):
            items = []
            while not self.parser.check_event(yaml.SequenceEndEvent):
                items.append(self.value(self.parser.get_event(), depth + 1))
            self.parser.get_event()
            return items
        mapping: dict[str, Any] = {}
        while not self.parser.check_event(yaml.MappingEndEvent):
            key_event = self.parser.get_event()
            if not isinstance(key_event, yaml.ScalarEvent):
                raise self.fail(key_event, 'a key must be a plain name, not a mapping, a '
                                'sequence or an alias')
            key = key_event.value
            if key in mapping and self.rcl:
                raise self.fail(key_event, f'key {key!r} is given twice in one mapping (rcl '
                                'would merge the two): give it once')
            mapping[key] = self.value(self.parser.get_event(), depth + 1)
        self.parser.get_event()
        return mapping

    def scalar(self, event: Any, top: bool) -> Any:
        if not self.rcl:
            return None
        if event.tag not in (None, '!', _STRING_TAG):
            raise self.fail(event, f'tag {event.tag} is not read (rcl ignores tags)')
        if event.tag == _STRING_TAG or event.style in ("'", '"'):
            return event.value
        if event.value == '':
            if top:
                return None  # an empty document
            raise self.fail(event, 'a key has no value (rcl refuses it)')
        return rcl_scalar(event.value)


def parse_yaml(text: str, source: str = 'the text', max_bytes: int = MAX_YAML_BYTES,
               rcl: bool = True) -> Any:
    """Return the value of a YAML text read as rcl reads a parameter file (see the module).

    With ``rcl`` false (a file that is not a parameter file: a bag's ``metadata.yaml``), the
    same bounds hold but scalars are typed as YAML types them (PyYAML's safe loader).
    Raises :class:`ConfigError` naming ``source`` (and the line) for text that is not YAML,
    is longer than ``max_bytes``, or holds what rcl does not read.
    """
    size = len(text.encode('utf-8', errors='replace'))
    if size > max_bytes:
        raise ConfigError(f'{source}: {size} bytes, more than the {max_bytes} read from such a '
                          'file')
    parser = _Parser(text)
    try:
        value = _Builder(parser, source, rcl).document()
        return value if rcl else yaml.load(text, Loader=_Parser)  # a safe loader
    except yaml.YAMLError as error:
        raise ConfigError(f'{source} is not valid YAML: {" ".join(str(error).split())}'
                          ) from error
    finally:
        parser.dispose()


def read_yaml_text(path: str | os.PathLike, max_bytes: int = MAX_YAML_BYTES) -> str:
    """Return the text of a YAML file of at most ``max_bytes``; :class:`ConfigError` if not."""
    path = Path(path)
    try:
        with path.open('rb') as stream:
            data = stream.read(max_bytes + 1)
    except OSError as error:
        raise ConfigError(f'cannot read {path}: {error.strerror}') from error
    if len(data) > max_bytes:
        raise ConfigError(f'{path}: more than the {max_bytes} bytes read from such a file '
                          '(refused unread)')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as error:
        raise ConfigError(f'{path} is not UTF-8 text: {error.reason} at byte {error.start}'
                          ) from error


def load_yaml(path: str | os.PathLike, max_bytes: int = MAX_YAML_BYTES) -> dict[str, Any]:
    """Load a YAML mapping from ``path`` (as :func:`parse_yaml`); :class:`ConfigError` if not."""
    document = parse_yaml(read_yaml_text(path, max_bytes), str(path), max_bytes)
    if not isinstance(document, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level')
    return document


def parameter_sections(document: Mapping[str, Any], source: str = ''
                       ) -> list[tuple[str, dict[str, Any]]]:
    """Return a parameter file's sections as rcl keeps them: ``[(node name, flat params)]``.

    A section's node name is the keys above its ``ros__parameters`` joined by ``/``
    (``lab: {jc: {ros__parameters: ...}}`` is ``lab/jc``; ``/**`` and ``jc`` are names too).
    Sections of one name are one entry, at the place the name first appears, a later value of
    a key replacing an earlier one; the list is in that order, which is the order rcl (and
    rclpy's ``Node``) applies them in.
    """
    where = f'{source}: ' if source else ''
    entries: dict[str, dict[str, Any]] = {}

    def walk(mapping: Mapping[str, Any], names: list[str]) -> None:
        for key, value in mapping.items():
            if not isinstance(value, Mapping):
                raise ConfigError(f'{where}{".".join(names + [str(key)])}: expected a '
                                  f'"{PARAMETERS_KEY}" mapping')
            if key == PARAMETERS_KEY:
                if not names:
                    raise ConfigError(f'{where}{PARAMETERS_KEY} needs a node name above it')
                entries.setdefault('/'.join(names), {}).update(flatten(value))
            else:
                walk(value, names + [str(key)])

    walk(document, [])
    return list(entries.items())


def _matches(section_name: str, node_fqn: str) -> bool:
    """Return whether a section's node name applies to the node ``node_fqn``, as rclpy decides.

    rclpy prefixes a missing ``/`` and turns each ``/*`` into the regular expression of one
    ``/name``, so ``/*`` matches one namespace level or name and ``/**`` any number of them.
    """
    name = section_name if section_name.startswith('/') else '/' + section_name
    try:
        return re.fullmatch(name.replace('/*', r'(/\w+)'), node_fqn) is not None
    except re.error:
        return False


def node_parameters(document: Mapping[str, Any], node_name: str, source: str = '') -> dict:
    """Return the ``ros__parameters`` rcl gives the node ``/node_name`` from a parameter file.

    rcl's precedence (rcl_yaml_param_parser, and rclpy's ``Node`` applying what it parsed):
    every section whose node name matches the node (``/**``, ``node_name``, ``/node_name``,
    ``/*``, ...) applies, in the order the names first appear in the file, each key of a later
    one replacing the earlier value (:func:`parameter_sections`). So in a file with
    ``node_name:`` above ``/**:``, the wildcard's values win, as they do in the node. Returns
    the parameters nested (``{'a': {'b': 1}}`` for ``a.b``).
    """
    where = f'{source}: ' if source else ''
    fqn = '/' + node_name.lstrip('/')
    merged: dict[str, Any] = {}
    found = False
    for name, params in parameter_sections(document, source):
        if _matches(name, fqn):
            merged.update(params)
            found = True
    if not found:
        raise ConfigError(f'{where}no section for node {node_name!r}')
    return _nested(merged, where)


def _nested(flat: Mapping[str, Any], where: str) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for name, value in flat.items():
        *parents, leaf = name.split('.')
        target = nested
        for part in parents:
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise ConfigError(f'{where}key {name!r} is under {part!r}, which is a value')
        if isinstance(target.get(leaf), dict):
            raise ConfigError(f'{where}key {name!r} is a value and a section')
        target[leaf] = value
    return nested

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


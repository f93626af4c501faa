"""The files generated from the suite's description, and the command that writes or checks them.

From :mod:`spot_gripper_ros.interface` and :mod:`spot_gripper_ros.launch_arguments`:

- ``README.md``'s topic, service and launch-argument tables: each between a
  ``<!-- generated: NAME ... -->`` and a ``<!-- end generated: NAME -->`` line, so the prose
  around them stays hand-written;
- ``docs/sros2/spot_gripper.policy.xml``, the SROS2 policy (:mod:`spot_gripper_ros.sros2_policy`).

``python -m spot_gripper_ros.generated`` (from the checkout, after ``source tools/env.sh``)
writes them; ``--check`` changes nothing and exits 1 naming each stale file.
``test/test_generated_files.py`` runs the check, so a change to the description that is not
regenerated fails the suite.
"""

import argparse
from collections.abc import Callable
from pathlib import Path
import sys

from spot_gripper.topics import TOPIC_TYPES
from spot_gripper_ros.interface import DEBUG, NODES, Topic
from spot_gripper_ros.launch_arguments import LAUNCH_FILES
from spot_gripper_ros.sros2_policy import sros2_policy

README = Path('README.md')
POLICY = Path('docs/sros2/spot_gripper.policy.xml')
#: the command the markers name
COMMAND = 'python -m spot_gripper_ros.generated'


def _cell(text: str) -> str:
    return text.replace('|', '\\|')


def _endpoints(topic_name: str, direction: str) -> str:
    """Return who publishes or subscribes ``topic_name``: nodes grouped by the same QoS."""
    groups: dict[str, list[str]] = {}
    for executable, interface in NODES.items():
        topics: tuple[Topic, ...] = getattr(interface, direction)
        for topic in topics:
            if topic.name == topic_name:
                when = '' if topic.when == 'always' else f'; {topic.when}'
                groups.setdefault(topic.text() + when, []).append(executable)
    return '; '.join(f'{", ".join(nodes)} ({text})' for text, nodes in groups.items()) or '—'


def topic_table() -> list[str]:
    """Return the README's topic table: per topic, its type and its endpoints with their QoS."""
    names = list(TOPIC_TYPES)
    for interface in NODES.values():
        names += [t.name for t in (*interface.publishes, *interface.subscribes)
                  if t.name not in names and t.when != DEBUG]
    lines = ['| topic | type | publishers (QoS) | subscribers (QoS) |', '|---|---|---|---|']
    for name in names:
        kind = TOPIC_TYPES.get(name) or next(
            t.type for i in NODES.values() for t in (*i.publishes, *i.subscribes)
            if t.name == name)
        lines.append(f'| `{name}` | `{kind}` | {_cell(_endpoints(name, "publishes"))} | '
                     f'{_cell(_endpoints(name, "subscribes"))} |')
    return lines


def service_table() -> list[str]:
    """Return the README's service table: each service of a node, its type and its callers."""
    lines = ['| service | type | served by | called by |', '|---|---|---|---|']
    for executable, interface in NODES.items():
        for service in interface.services:
            name = service.name.replace('~/', f'/{executable}/').replace('{joint}', '<joint>')
            callers = [caller for caller, other in NODES.items() for client in other.clients
                       if f'/{client.name}' == name] or ['the operator']
            note = f': {service.note}' if service.note else ''
            lines.append(f'| `{name}` | `{service.type}` | {executable}{_cell(note)} | '
                         f'{", ".join(callers)} |')
    return lines


def launch_argument_tables() -> list[str]:
    """Return one table per launch file: each argument, its default, choices and meaning."""
    lines: list[str] = []
    for launch_file, arguments in LAUNCH_FILES.items():
        if lines:
            lines.append('')
        lines += [f'`{launch_file}`:', '', '| argument | default | choices | what |',
                  '|---|---|---|---|']
        for argument in arguments:
            default = f'`{argument.default}`' if argument.default else '(empty)'
            choices = ', '.join(argument.choices) if argument.choices else ''
            lines.append(f'| `{argument.name}` | {default} | {choices} | '
                         f'{_cell(argument.description)} |')
    return lines


#: README section name -> its generated lines
SECTIONS: dict[str, Callable[[], list[str]]] = {
    'topics': topic_table,
    'services': service_table,
    'launch arguments': launch_argument_tables,
}


def with_sections(text: str) -> str:
    """Return the README ``text`` with every generated section replaced by what it is now.

    Raises ValueError naming a section whose markers are missing or out of order.
    """
    lines = text.split('\n')
    for name, generate in SECTIONS.items():
        begin = f'<!-- generated: {name} ({COMMAND}) -->'
        end = f'<!-- end generated: {name} -->'
        if begin not in lines or end not in lines or lines.index(end) < lines.index(begin):
            raise ValueError(f'README.md has no section between {begin!r} and {end!r}')
        first, last = lines.index(begin), lines.index(end)
        lines[first + 1:last] = generate()
    return '\n'.join(lines)


def generated_files(workspace: Path) -> dict[Path, str]:
    """Return each generated file of the checkout ``workspace`` with the text it must hold."""
    readme = workspace / README
    return {readme: with_sections(readme.read_text(encoding='utf-8')),
            workspace / POLICY: sros2_policy()}


def stale_files(workspace: Path) -> list[Path]:
    """Return the generated files of ``workspace`` that differ from what the description gives."""
    return _differing(generated_files(workspace))


def _differing(files: dict[Path, str]) -> list[Path]:
    return [path for path, text in files.items()
            if not path.is_file() or path.read_text(encoding='utf-8') != text]


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` only check) the generated files; return the exit status."""
    parser = argparse.ArgumentParser(
        prog=COMMAND, description='Write the README topic and launch-argument tables and the '
        'SROS2 policy from spot_gripper_ros.interface (run from the checkout).')
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 naming each file that is stale')
    parser.add_argument('--workspace', type=Path, default=Path.cwd(),
                        help='the checkout (default: the current directory)')
    options = parser.parse_args(argv)
    workspace = options.workspace
    if not (workspace / README).is_file() or not (workspace / POLICY).parent.is_dir():
        print(f'{COMMAND}: {workspace} is not the checkout (no README.md and docs/sros2/)',
              file=sys.stderr)
        return 2
    try:
        files = generated_files(workspace)
    except ValueError as error:
        print(f'{COMMAND}: {error}', file=sys.stderr)
        return 1
    stale = _differing(files)
    if options.check:
        for path in stale:
            print(f'{COMMAND}: {path} is stale: run {COMMAND}', file=sys.stderr)
        return 1 if stale else 0
    for path in stale:
        path.write_text(files[path], encoding='utf-8')
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

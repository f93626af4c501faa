"""Starting and stopping node processes, as ``ros2 run`` and ``ros2 launch`` would.

Used by the project's own launcher (where ``ros2 launch`` is not installed) and by the system
tests. A process is stopped with SIGINT first (the node's clean shutdown: servos safe, bags
closed), then SIGTERM, then SIGKILL, each after a bounded wait.
"""

from collections.abc import Mapping, Sequence
import os
from pathlib import Path
import signal
import subprocess
import tempfile
from typing import Any

from ament_index_python.packages import get_package_prefix

PACKAGE = 'spot_gripper_ros'


def executable_path(name: str, package: str = PACKAGE) -> Path:
    """Return ``<prefix>/lib/<package>/<name>``, what ``ros2 run package name`` executes."""
    path = Path(get_package_prefix(package)) / 'lib' / package / name
    if not path.is_file():
        raise FileNotFoundError(f'no executable {name!r} in {path.parent}; run tools/setup.sh')
    return path


def ros_arguments(parameters: Mapping[str, Any] | None = None,
                  params_files: Sequence[str | os.PathLike] = (),
                  remappings: Mapping[str, str] | None = None,
                  node_name: str | None = None) -> list[str]:
    """Return ``--ros-args`` for parameter files, ``name:=value`` parameters and remappings."""
    args = ['--ros-args']
    if node_name:
        args += ['-r', f'__node:={node_name}']
    for path in params_files:
        args += ['--params-file', str(path)]
    for name, value in (parameters or {}).items():
        args += ['-p', f'{name}:={_yaml_value(value)}']
    for source, target in (remappings or {}).items():
        args += ['-r', f'{source}:={target}']
    return args


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return repr(value)


class NodeProcess:
    """One executable of the workspace running as its own process, output kept in a log file.

    Parameters
    ----------
    name
        Executable name in ``lib/spot_gripper_ros`` (or a full command with ``command``).
    arguments
        Extra command-line arguments (e.g. from :func:`ros_arguments`).
    env
        Environment; default the current one.
    log_dir
        Where the output goes (``<log_dir>/<name>.log``); default a temporary directory.

    """

    def __init__(self, name: str, arguments: Sequence[str] = (),
                 env: Mapping[str, str] | None = None, log_dir: str | os.PathLike | None = None,
                 command: Sequence[str] | None = None) -> None:
        self.name = name
        self.command = list(command) if command else [str(executable_path(name))]
        self.command += list(arguments)
        self.env = dict(env if env is not None else os.environ)
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix='spot_gripper_'))
        self.log_path = self.log_dir / f'{name}.log'
        self.process: subprocess.Popen | None = None

    def start(self) -> 'NodeProcess':
        """Start the process; return self."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        with self.log_path.open('ab') as log:
            self.process = subprocess.Popen(
                self.command, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                env=self.env)
        return self

    @property
    def running(self) -> bool:
        """Return whether the process has been started and not yet exited."""
        return self.process is not None and self.process.poll() is None

    @property
    def returncode(self) -> int | None:
        """Return the exit status, or None while it runs."""
        return None if self.process is None else self.process.poll()

    def output(self) -> str:
        """Return what the process has printed so far."""
        try:
            return self.log_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` to the process if it runs."""
        if self.running and self.process is not None:
            self.process.send_signal(signum)

    def wait(self, timeout: float) -> int | None:
        """Wait up to ``timeout`` seconds for the exit; return the status or None."""
        if self.process is None:
            return None
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 10.0) -> int | None:
        """Stop with SIGINT, escalating to SIGTERM and SIGKILL; return the exit status."""
        if self.process is None:
            return None
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.running:
                break
            self.process.send_signal(signum)
            self.wait(timeout)
        return self.process.wait()

    def __enter__(self) -> 'NodeProcess':
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

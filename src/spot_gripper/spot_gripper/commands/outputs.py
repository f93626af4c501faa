"""Where a ``spot-gripper`` subcommand may write, and how, so that nothing half-done looks done.

Every subcommand that writes (``tune --out``, ``identify --plant-out`` and its plot,
``calibrate --out``, ``campaign --out``, ``bag-recover --output``) names its targets through
:class:`OutputFile` or :class:`OutputFolder` and writes them inside :func:`staged`:

1. Nothing is written under the package's parameter files (:func:`shipped_config_dirs`: the
   checkout's ``config/``, every installed ``share/spot_gripper/config``, and
   ``$SPOT_GRIPPER_CONFIG``), ``--force`` or not: a tuned or fitted file is copied there by
   hand.
2. An existing file is replaced only when it is a file of the same kind that this command
   writes (:class:`FileKind`: its first line, or a figure's format), or with ``--force``; a
   file the run reads is never replaced.
3. A folder (``campaign --out``) replaces its target only when the target is missing, empty,
   or an earlier output of the same command that holds nothing else: the folder's record
   (:data:`RECORD`) lists what that command wrote into it. A folder with anything else in it
   is left alone (no ``--force``: replacing a folder would delete what it holds).
4. The targets are checked when they are named, before any work: a path that is a folder
   where a file belongs (or the reverse), a folder that cannot be written in, a file of
   another kind — one line at the start, not after an hour of simulation.
5. Each output is built under a temporary name beside its target (``.NAME.partial-*``) and
   renamed into place only when every output of the command is complete, with Ctrl-C and
   SIGTERM held off for those renames. A failure or an interrupt before that removes the
   temporaries and leaves every target as it was.
"""

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
import os
from pathlib import Path
import re
import shutil
import signal
import tempfile
import threading
from typing import Any

from spot_gripper.commands.options import CommandError, Interrupted

#: The file in an output folder that names the command that wrote it and what it wrote.
RECORD = '.written-by-spot-gripper'

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def shipped_config_dirs() -> list[Path]:
    """Return every folder holding the package's parameter files (resolved, existing ones)."""
    from spot_gripper import config

    found = [Path(config.__file__).resolve().parents[3] / 'config']
    override = os.environ.get('SPOT_GRIPPER_CONFIG')
    if override:
        found.append(Path(override))
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            found.append(Path(prefix) / 'share' / 'spot_gripper' / 'config')
    dirs: list[Path] = []
    for candidate in found:
        resolved = candidate.resolve()
        if resolved.is_dir() and resolved not in dirs:
            dirs.append(resolved)
    return dirs


@dataclass(frozen=True)
class FileKind:
    """The kind of file a command writes, and how such a file is recognised.

    ``first_line``: a text file starts with a line matching it; ``magic``: a binary file
    starts with these bytes (a PNG figure).
    """

    command: str
    name: str
    first_line: re.Pattern[str] | None = None
    magic: bytes | None = None

    def made(self, path: Path) -> bool:
        """Return True if the file at ``path`` is of this kind."""
        try:
            with path.open('rb') as stream:
                start = stream.read(4096)
        except OSError:
            return False
        if self.magic is not None:
            return start.startswith(self.magic)
        if self.first_line is None:
            return False
        line = start.split(b'\n', 1)[0].decode('utf-8', errors='replace')
        return self.first_line.match(line) is not None


def figure_kind(command: str) -> FileKind:
    """Return the kind of the PNG figures ``command`` draws."""
    return FileKind(command, 'PNG figure', magic=PNG_MAGIC)


def _shipped(resolved: Path) -> Path | None:
    """Return the shipped folder ``resolved`` lies in or holds (None if neither)."""
    for shipped in shipped_config_dirs():
        if resolved.is_relative_to(shipped) or shipped.is_relative_to(resolved):
            return shipped
    return None


def _check_folder_writable(folder: Path, option: str) -> None:
    """Raise :class:`CommandError` unless a file can be made in ``folder``'s nearest folder."""
    existing = folder
    while not existing.exists():
        if existing.is_symlink():
            raise CommandError(f'{option}: {existing} is a link to nothing')
        existing = existing.parent
    if not existing.is_dir():
        raise CommandError(f'{option}: {existing} is a file, not a folder')
    try:
        handle, probe = tempfile.mkstemp(dir=existing, prefix='.spot-gripper-probe-')
    except OSError as error:
        raise CommandError(f'{option}: cannot write in {existing}: {error.strerror}') from None
    os.close(handle)
    os.unlink(probe)


class _Output:
    """What :class:`OutputFile` and :class:`OutputFolder` share: the target and its staging."""

    def __init__(self, path: str | os.PathLike[str], option: str) -> None:
        self.shown = str(path)
        self.option = option
        self.target = Path(path).resolve()
        self.staging: Path | None = None   # the temporary being built, once staged
        self._made_parents: list[Path] = []
        shipped = _shipped(self.target)
        if shipped is not None:
            where = 'is in' if self.target.is_relative_to(shipped) else 'holds'
            raise CommandError(f'{option} {self.shown} {where} the shipped parameter files '
                               f'({shipped}), which no command writes: write to another path '
                               '(and copy the result there by hand)')
        _check_folder_writable(self.target.parent, f'{option} {self.shown}')

    def _make_parents(self) -> None:
        missing = []
        folder = self.target.parent
        while not folder.exists():
            missing.append(folder)
            folder = folder.parent
        for folder in reversed(missing):
            folder.mkdir()
            self._made_parents.append(folder)

    def stage(self) -> None:
        """Make the temporary this output is built in (:attr:`staging`)."""
        raise NotImplementedError

    def check(self) -> None:
        """Raise :class:`CommandError` if the target may not be replaced (now)."""
        raise NotImplementedError

    def commit(self) -> None:
        """Move the staged output over the target."""
        raise NotImplementedError

    def discard(self) -> None:
        """Remove the temporary and any folder made for it; the target is left as it was."""
        raise NotImplementedError

    def _remove_made_parents(self) -> None:
        for folder in reversed(self._made_parents):
            try:
                folder.rmdir()
            except OSError:
                break
        self._made_parents = []


class OutputFile(_Output):
    """A file a command writes: checked when named, written whole or not at all.

    ``kind``: what the command writes there (rule 2); ``force``: replace a file of another
    kind; ``reads``: the files the run reads, never replaced.
    """

    def __init__(self, path: str | os.PathLike[str], kind: FileKind, *, option: str,
                 force: bool = False, reads: Sequence[str | os.PathLike[str]] = ()) -> None:
        super().__init__(path, option)
        self.kind = kind
        self.force = force
        if self.target in {Path(p).resolve() for p in reads}:
            raise CommandError(f'{option} {self.shown} is a file this run reads: write to '
                               'another path')
        self.check()

    def check(self) -> None:
        """Raise :class:`CommandError` if the target may not be replaced (now)."""
        where = f'{self.option} {self.shown}'
        if self.target.is_dir():
            raise CommandError(f'{where} is a folder: name the file to write')
        if self.target.exists() and not self.force and not self.kind.made(self.target):
            raise CommandError(f'{where} exists and is not a {self.kind.name} that '
                               f'spot-gripper {self.kind.command} wrote: left alone (name '
                               'another file, or --force to replace it)')

    def stage(self) -> None:
        """Make an empty temporary file beside the target (:attr:`staging`)."""
        self._make_parents()
        handle, name = tempfile.mkstemp(dir=self.target.parent,  # the suffix kept: a format
                                        prefix=f'.{self.target.stem}.partial-',
                                        suffix=self.target.suffix)
        os.close(handle)
        self.staging = Path(name)

    def commit(self) -> None:
        """Rename the staged file over the target (its data on disk first)."""
        assert self.staging is not None
        with self.staging.open('rb+') as stream:
            os.fsync(stream.fileno())
        os.chmod(self.staging, 0o644)
        os.replace(self.staging, self.target)
        self.staging = None
        self._made_parents = []

    def discard(self) -> None:
        """Remove the temporary file and any folder made for it."""
        if self.staging is not None:
            self.staging.unlink(missing_ok=True)
            self.staging = None
        self._remove_made_parents()


class OutputFolder(_Output):
    """A folder a command fills: checked when named, moved into place when complete.

    ``replace`` False: the target must not exist (``bag-recover``); True: rule 3, and the
    folder gets its :data:`RECORD`.
    """

    def __init__(self, path: str | os.PathLike[str], command: str, *, option: str,
                 replace: bool = True) -> None:
        super().__init__(path, option)
        self.command = command
        self.replace = replace
        self._holder: Path | None = None
        self.check()

    def check(self) -> None:
        """Raise :class:`CommandError` if the target may not be replaced (now)."""
        where = f'{self.option} {self.shown}'
        if not self.target.exists():
            return
        if not self.target.is_dir():
            raise CommandError(f'{where} is a file, not a folder')
        if not self.replace:
            raise CommandError(f'{where} exists already: name another folder')
        entries = sorted(p.name for p in self.target.iterdir())
        if not entries:
            return
        recorded = self._recorded()
        if recorded is None:
            raise CommandError(f'{where} holds files spot-gripper {self.command} did not '
                               f'write ({entries[0]}, ...): left alone (name another folder, '
                               'or empty it)')
        foreign = [name for name in entries if name != RECORD and name not in recorded]
        if foreign:
            raise CommandError(f'{where} holds {foreign[0]}, which spot-gripper '
                               f'{self.command} did not write there: left alone (name another '
                               'folder, or move it out)')

    def _recorded(self) -> set[str] | None:
        """Return what the target's record lists (None: no record of this command)."""
        try:
            lines = (self.target / RECORD).read_text(encoding='utf-8').splitlines()
        except (OSError, UnicodeDecodeError):
            return None
        if not lines or lines[0] != f'spot-gripper {self.command}':
            return None
        return set(lines[1:])

    def stage(self) -> None:
        """Name the temporary folder beside the target (:attr:`staging`).

        The command makes that folder (a writer that refuses an existing folder, such as a
        bag's, makes it itself); it keeps the target's name, for files named after it.
        """
        self._make_parents()
        self._holder = Path(tempfile.mkdtemp(dir=self.target.parent,
                                             prefix=f'.{self.target.name}.partial-'))
        self.staging = self._holder / self.target.name

    def commit(self) -> None:
        """Record what the folder holds, then swap it with the target."""
        assert self.staging is not None and self._holder is not None
        if not self.staging.is_dir():
            raise CommandError(f'{self.option} {self.shown}: nothing was written')
        if self.replace:
            entries = sorted(p.name for p in self.staging.iterdir())
            (self.staging / RECORD).write_text(
                '\n'.join([f'spot-gripper {self.command}', *entries]) + '\n', encoding='utf-8')
        replaced = self._holder / '.replaced'
        if self.target.exists():
            self.target.rename(replaced)
        try:
            self.staging.rename(self.target)
        except OSError:
            if replaced.exists():
                replaced.rename(self.target)
            raise
        self.staging = None
        self._made_parents = []
        self.discard()

    def discard(self) -> None:
        """Remove the temporary folder (and the replaced target) and any folder made."""
        if self._holder is not None:
            shutil.rmtree(self._holder, ignore_errors=True)
            self._holder = None
        self.staging = None
        self._remove_made_parents()


@contextmanager
def staged(*outputs: _Output) -> Iterator[None]:
    """Stage ``outputs``, run the block that fills them, then move them all into place.

    An exception in the block (Ctrl-C included) removes every temporary and leaves every
    target as it was. The targets are checked again before the move (something may have
    appeared there while the command ran); the renames run with Ctrl-C and SIGTERM held,
    and a signal that came meanwhile is raised after them as :class:`Interrupted` saying
    what was written.
    """
    try:
        for output in outputs:
            output.stage()
        yield
        for output in outputs:
            output.check()
    except BaseException:
        for output in outputs:
            output.discard()
        raise
    with _signals_held() as held:
        done = []
        try:
            for output in outputs:
                output.commit()
                done.append(output.shown)
        finally:
            for output in outputs:
                output.discard()
    if held:
        raise Interrupted(held[0], 'wrote ' + ', '.join(done) + ' just before')


@contextmanager
def _signals_held() -> Iterator[list[int]]:
    """Hold Ctrl-C and SIGTERM for the block; yield the list of those that came meanwhile."""
    arrived: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield arrived
        return

    def note(signum: int, frame: Any) -> None:
        arrived.append(signum)

    previous = {signum: signal.signal(signum, note)
                for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield arrived
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)

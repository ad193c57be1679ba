# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Files that are either whole or absent: write to a temporary file, then rename.

Temporary files are hidden siblings of their target whose name carries the writer's
process ID (``.NAME.PID.RANDOM.tmp``), so that what a killed process left behind can
be told apart from what a running one is writing: :func:`remove_stale_temporaries`
removes the former on the next run. New files get the mode the umask gives (0666
minus the umask, as ``open`` and every other tool do); a file that is rewritten
keeps its mode.

A symbolic link is followed: its target is replaced (atomically, in the target's
directory) and the link kept. What is not a regular file (a device such as
/dev/null, a FIFO) cannot be replaced by a rename without destroying it: it is
written through, as ``>`` in a shell does. A path that names one of this process's
open descriptors (``/dev/stdout``, ``/dev/fd/N``, ``/proc/self/fd/N``, or a link to
one) is written through that descriptor, whatever it is open on: ``--output
/dev/stdout > out.txt`` writes where standard output goes, at its position, as if
printed (a rename would replace ``out.txt`` behind the shell's back and lose what
else goes to standard output).
"""

import contextlib
import errno
import fcntl
import os
import re
import shutil
import stat
import sys
import tempfile
import time
from typing import Callable, List, Optional, Tuple


def _umask() -> int:
    # Linux tells the umask in /proc; os.umask can only read it by setting it, which
    # would race with files other threads create meanwhile.
    with contextlib.suppress(OSError, ValueError):
        with open('/proc/self/status', encoding='ascii') as stream:
            for line in stream:
                if line.startswith('Umask:'):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode(path: str) -> int:
    """Return the mode for writing ``path``: its own if it exists, else 0666 minus umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


def temporary_name(path: str) -> str:
    """Return the prefix of a temporary sibling of ``path``: ``.NAME.PID.``."""
    return f'.{os.path.basename(path)}.{os.getpid()}.'


#: A path naming an open descriptor of a process: /dev/fd/N, /proc/PID/fd/N.
_DESCRIPTOR = re.compile(r'/(?:dev|proc/(?P<pid>self|thread-self|\d+))/fd/(?P<fd>\d+)')
#: Links followed at most in one path, as Linux does (MAXSYMLINKS).
_MAX_LINKS = 40


def own_descriptor(path: str) -> Optional[int]:
    """
    Return N when ``path`` names this process's open descriptor N, else None.

    ``/dev/stdout`` (a link to /proc/self/fd/1), ``/dev/fd/N``, ``/proc/self/fd/N``
    and links to them: the links are followed one at a time, because resolving the
    whole path would go on to the file the descriptor is open on.
    """
    current = os.path.abspath(path)
    for _ in range(_MAX_LINKS):
        match = _DESCRIPTOR.fullmatch(current)
        if match and match.group('pid') in (None, 'self', 'thread-self', str(os.getpid())):
            return int(match.group('fd'))
        try:
            target = os.readlink(current)
        except OSError:
            return None
        current = os.path.normpath(os.path.join(os.path.dirname(current), target))
    return None


def unwritable_reason(path: str) -> str:
    """
    Return '' when :func:`atomic_open` can write ``path``, else why not (one line).

    Links are followed (the target is what is replaced). The temporary sibling and the
    rename need the directory to exist and be writable; a device or FIFO is written
    through, so it must be writable itself, and so must a descriptor of this process
    (:func:`own_descriptor`).
    """
    descriptor = own_descriptor(path)
    if descriptor is not None:
        try:
            flags = fcntl.fcntl(descriptor, fcntl.F_GETFL)
        except OSError:
            return f'{path}: descriptor {descriptor} is not open'
        if flags & os.O_ACCMODE == os.O_RDONLY:
            return f'{path}: descriptor {descriptor} is not open for writing'
        return ''
    target = os.path.realpath(path) if os.path.islink(path) else os.path.abspath(path)
    directory = os.path.dirname(target)
    if not os.path.isdir(directory):
        return f'{path}: no such directory {directory}'
    if is_special(target):
        if not os.access(target, os.W_OK):
            return f'{path}: cannot write it'
    elif not os.access(directory, os.W_OK | os.X_OK):
        return f'{path}: cannot write in {directory}'
    return ''


@contextlib.contextmanager
def atomic_open(path: str, mode: str = 'w', **kwargs):
    """
    Open a temporary file beside ``path``; on success it replaces ``path``.

    The data is flushed and synced before the rename, so a crash leaves either the
    old file or the new one; on an exception the temporary file is removed and
    ``path`` is untouched. ``mode`` is 'w' or 'wb'; other arguments go to open().
    The file gets :func:`file_mode` (an existing file's mode, else the umask's).
    A symbolic link's target is replaced; a device, a FIFO or a descriptor of this
    process (``/dev/stdout``) is written through (module docstring).
    """
    descriptor = own_descriptor(path)
    if descriptor is not None:
        # What Python has buffered for the descriptor goes first, as it was printed first.
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(AttributeError, OSError, ValueError):
                if stream.fileno() == descriptor:
                    stream.flush()
        with open(os.dup(descriptor), mode, **kwargs) as stream:
            yield stream
        return
    shown, path = path, os.path.realpath(path)
    if is_special(path):
        with open(path, mode, **kwargs) as stream:
            yield stream
        return
    if os.path.isdir(path):
        raise IsADirectoryError(errno.EISDIR, 'is a directory; not overwriting it', shown)
    directory = os.path.dirname(path)
    sweep_temporaries(directory, path)
    permissions = file_mode(path)
    handle, tmp = tempfile.mkstemp(prefix=temporary_name(path), suffix='.tmp',
                                   dir=directory)
    try:
        os.fchmod(handle, permissions)
        try:
            with os.fdopen(handle, mode, **kwargs) as stream:
                yield stream
                stream.flush()
                os.fsync(stream.fileno())
        except OSError as exc:
            raise named_write_error(exc, shown) from None
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def is_special(path: str) -> bool:
    """Whether ``path`` (links followed) exists and is neither a file nor a directory."""
    try:
        kind = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(kind) or stat.S_ISDIR(kind))


def temporary_pattern(path: str) -> 're.Pattern':
    """Match the temporaries of ``path`` (``.NAME.PID.tmp``, ``.NAME.PID.RANDOM.tmp``)."""
    name = re.escape(os.path.basename(os.fspath(path)))
    return re.compile(rf'^\.{name}\.(?P<pid>\d+)(?:\.[^.]+)?\.tmp$')


class WriteError(OSError):
    """
    An OSError while writing an output (disk full, ...), said with the file it hit.

    ``strerror`` is the reason alone (``File too large``), for callers that say what
    they were writing themselves; ``str()`` is the whole line.
    """

    def __str__(self) -> str:
        return f'{self.filename}: cannot write it: {self.strerror}'


def named_write_error(exc: OSError, path) -> OSError:
    """
    Return ``exc`` as a :class:`WriteError` naming ``path``, the output being written.

    A write that fails for want of space (``No space left on device``) raises an
    OSError without a file name; the user needs the name of the output, not of its
    hidden temporary. An OSError that names a file already is returned as it is.
    """
    if exc.filename is not None or isinstance(exc, WriteError):
        return exc
    reason = exc.strerror or str(exc) or type(exc).__name__
    return WriteError(exc.errno, reason, os.fspath(path))


#: Any temporary this package writes beside an output: ``.NAME.PID.tmp`` (a bag's
#: directory, a CSV beside a bag) or ``.NAME.PID.XXXXXXXX.tmp`` (:func:`atomic_open`'s,
#: with mkstemp's 8 random characters).
ANY_TEMPORARY = re.compile(r'^\.(?P<name>.+)\.(?P<pid>\d+)(?:\.[a-z0-9_]{8})?\.tmp$')
#: What a bag's temporary directory holds: ``NAME`` (the bag being written) and what
#: :func:`scrpe_ros.bag.storage.atomic_bag_writer` and its split writer put beside it.
_BAG_TEMPORARY_ENTRIES = ('', '.old', '.parts')


def _ours(path: str, match: 're.Match') -> bool:
    """Whether a temporary ``path`` matched by :data:`ANY_TEMPORARY` is laid out as ours."""
    if not os.path.isdir(path) or os.path.islink(path):
        return True
    name = match.group('name')
    try:
        entries = os.listdir(path)
    except OSError:
        return False
    return all(entry in [name + end for end in _BAG_TEMPORARY_ENTRIES] for entry in entries)


def sweep_temporaries(directory: str, path,
                      warn: Optional[Callable[[str], None]] = None) -> List[str]:
    """
    Remove the stale temporaries in ``directory`` before writing ``path`` there.

    First those of ``path`` itself (:func:`temporary_pattern`), then those a killed run
    left for any other output in that directory (:data:`ANY_TEMPORARY`; a directory
    only when laid out as a bag's temporary), as docs/commands.md promises: "removed
    by the next write into that directory". Returns the paths removed.
    """
    warn = warn_stderr if warn is None else warn
    removed = remove_stale_temporaries(directory, temporary_pattern(path), warn=warn)
    return removed + remove_stale_temporaries(directory, ANY_TEMPORARY, warn=warn,
                                              check=_ours)


def read_bounded(path: str, limit: int, what: str, error: Callable[[str], Exception]) -> bytes:
    """
    Return the bytes of the file ``path``, at most ``limit`` of them read.

    A missing file, a directory, an unreadable one or one longer than ``limit`` bytes
    raises ``error(message)``, one line naming ``path`` and ``what`` it should be
    (``'robot file'``, ``'URDF'``).
    """
    try:
        with open(path, 'rb') as stream:
            raw = stream.read(limit + 1)
    except FileNotFoundError:
        raise error(f'{path}: no such {what}') from None
    except IsADirectoryError:
        raise error(f'{path}: is a directory, not a {what}') from None
    except OSError as exc:
        raise error(f'{path}: cannot read: {exc.strerror}') from None
    if len(raw) > limit:
        raise error(f'{path}: larger than {limit >> 20} MB, not a {what}')
    return raw


def warn_stderr(message: str) -> None:
    """Print one warning line on standard error."""
    print(f'scrpe_ros: warning: {message}', file=sys.stderr)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # it exists (another user's), or we cannot tell: leave it alone
    return True


def _size_and_age(path: str) -> Tuple[int, float]:
    """Bytes under ``path`` and seconds since anything in it was modified."""
    if os.path.isdir(path) and not os.path.islink(path):
        stats = [os.stat(path)] + [os.stat(os.path.join(root, name))
                                   for root, _, names in os.walk(path) for name in names]
        size = sum(s.st_size for s in stats[1:])
    else:
        stats = [os.stat(path)]
        size = stats[0].st_size
    return size, time.time() - max(s.st_mtime for s in stats)


#: A temporary of a PID that does not run here is left alone until it has not changed
#: for this long (s): on a shared file system its writer may run on another machine.
STALE_AFTER_S = 60.0


def remove_stale_temporaries(directory: str, pattern: 're.Pattern',
                             warn: Optional[Callable[[str], None]] = warn_stderr,
                             check: Optional[Callable[[str, 're.Match'], bool]] = None
                             ) -> List[str]:
    """
    Remove the temporaries in ``directory`` of processes that are no longer running.

    ``pattern`` matches the names of the temporaries looked at (:func:`temporary_pattern`)
    and captures the PID of their writer as ``pid``; one whose PID is not a running
    process and that has not changed for :data:`STALE_AFTER_S` was left by a killed
    run. ``check(path, match)``, if given, must also accept it. ``warn`` gets one line
    saying what was removed. Returns the paths removed.
    """
    try:
        entries = os.listdir(directory or '.')
    except OSError:
        return []
    removed, size = [], 0
    for entry in entries:
        match = pattern.match(entry)
        if match is None:
            continue
        pid = int(match.group('pid'))
        if _alive(pid):
            continue
        path = os.path.join(directory, entry)
        try:
            if check is not None and not check(path, match):
                continue
            entry_size, age = _size_and_age(path)
            if age < STALE_AFTER_S:
                continue
            size += entry_size
            if os.path.isdir(path) and not os.path.islink(path):
                shutil.rmtree(path)
            else:
                os.unlink(path)
        except OSError:
            continue
        removed.append(path)
    if removed and warn is not None:
        what = removed[0] if len(removed) == 1 else f'{len(removed)} files in {directory}'
        warn(f'removed {what} ({_human(size)}), left by a process that no longer runs')
    return removed


def _human(size: int) -> str:
    if size < 1024:
        return f'{size} bytes'
    if size < 1024 ** 2:
        return f'{size / 1024:.0f} KB'
    return f'{size / 1024 ** 2:.0f} MB'

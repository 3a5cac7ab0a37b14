"""Crash-safe file writes (a reader sees the old file or the new one, never half of one)
and folder locks (one writer per folder).

:func:`atomic_file` / :func:`atomic_write` write a temporary file next to the target,
fsync it and rename it over the target; the file gets the permissions an ordinary
``open(path, "w")`` would give it (``0o666`` less the process umask: ``0o644`` under the
usual umask 022, ``0o600`` under 077).

:func:`folder_lock` holds an exclusive ``fcntl.flock`` on ``<folder>/.lock`` for the
duration of a ``with`` block: a second writer (another process, or another
``folder_lock`` of the same folder in this one) is refused at once with a
:class:`~balance_env.errors.BalanceEnvLockedError` naming the holder's pid, which the
holder writes into the lock file.  The lock belongs to the open file, so it goes when the
holder exits, however it exits: a lock file left by a killed process does not block the
next one.  POSIX only (``fcntl``); on a network file system ``flock`` is only as good as
the server's support for it.

A write that the operating system refuses (the disk full, ``ENOSPC``; a quota,
``EDQUOT``; any other ``OSError``) is one :class:`BalanceEnvWriteError` naming the file
and why (:func:`write_error`), raised once: the temporary file is removed, the target
left as it was, and the file object is closed without a second attempt to flush it.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .errors import BalanceEnvError, BalanceEnvFileError, BalanceEnvLockedError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["atomic_file", "atomic_write", "file_mode", "folder_lock", "LOCK_NAME", "BalanceEnvWriteError",
           "write_error", "DISK_FULL"]

#: The lock file's name inside a locked folder.
LOCK_NAME = ".lock"

#: The ``errno`` values that mean "no room left": the disk full, a quota exceeded.
DISK_FULL = frozenset(e for e in (errno.ENOSPC, getattr(errno, "EDQUOT", None)) if e is not None)


class BalanceEnvWriteError(BalanceEnvError, OSError):
    """A file that cannot be written: the disk is full (:data:`DISK_FULL`) or the system
    refused the write.  ``path`` is the file, ``errno`` the system's error number; the
    message names both the file and why (:func:`write_error`)."""

    def __init__(self, message: str, path=None, code: int | None = None):
        super().__init__(message)
        self.path, self.errno = path, code

    def __str__(self) -> str:  # OSError's own __str__ would print "[Errno ...]" forms of its args
        return str(self.args[0]) if self.args else ""


def write_error(path: str | Path, exc: OSError, what: str = "") -> BalanceEnvWriteError:
    """The :class:`BalanceEnvWriteError` of ``exc`` (an ``OSError`` while writing
    ``path``; ``what``: what the file is, e.g. ``"the manifest"``): "cannot write PATH:
    the disk is full (No space left on device)" for :data:`DISK_FULL`, else the
    system's reason.  An error that already is one is returned as it is."""
    if isinstance(exc, BalanceEnvWriteError):
        return exc
    code = getattr(exc, "errno", None)
    reason = getattr(exc, "strerror", None) or (os.strerror(code) if code else None) or str(exc) or type(exc).__name__
    why = f"the disk is full ({reason}): free some space and run it again" if code in DISK_FULL else reason
    return BalanceEnvWriteError(f"cannot write {path}{f' ({what})' if what else ''}: {why}", path=Path(path),
                                code=code)


_umask_guard = threading.Lock()
#: The file descriptors of the locks this process holds (closed in a forked child).
_held: set[int] = set()


def _umask() -> int:
    """The process umask, without changing it where Linux shows it (``/proc/self/status``,
    Linux 4.7+); elsewhere by setting and restoring it (under a lock: other threads of
    this module never see the temporary value)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_guard:
        old = os.umask(0o022)
        os.umask(old)
    return old


def file_mode() -> int:
    """The permissions a new file gets: ``0o666`` less the process umask."""
    return 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_file(path: str | Path, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file next to ``path``; on a clean exit it is flushed, fsync'ed,
    given the permissions of :func:`file_mode` and renamed over ``path``; on an exception
    it is removed (``path`` is left as it was).  An ``OSError`` on the way (the disk
    full) is raised once, as a :class:`BalanceEnvWriteError` naming ``path``."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    except OSError as exc:
        raise write_error(path, exc) from exc
    f = None
    try:
        f = os.fdopen(fd, mode)
        yield f
        f.flush()
        os.fsync(f.fileno())
        f.close()
        os.chmod(tmp, file_mode())  # mkstemp makes it private (0o600)
        os.replace(tmp, path)
    except OSError as exc:
        raise write_error(path, exc) from exc
    finally:
        if f is None:
            with contextlib.suppress(OSError):
                os.close(fd)
        elif not f.closed:
            with contextlib.suppress(OSError):  # a failed flush fails again here: once is enough
                f.close()
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_file(path, "w") as f:
        f.write(text)


def _close_held_in_child() -> None:
    """A forked child (a worker pool) must not keep its parent's locks alive: close its
    copies (the parent's lock stays, flock goes only when every copy is closed)."""
    for fd in list(_held):
        with contextlib.suppress(OSError):
            os.close(fd)
    _held.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_held_in_child)


def _holder(fd: int) -> int | None:
    """The pid a lock file names (its first line), ``None`` if it names none (yet)."""
    for _ in range(20):  # the holder writes its pid just after taking the lock
        with contextlib.suppress(OSError, ValueError):
            text = os.pread(fd, 64, 0).decode("ascii", "replace")
            if text.strip():
                return int(text.split()[0])
        time.sleep(0.01)
    return None


def _make_folder(folder: Path, what: str) -> list[Path]:
    """Create ``folder`` and its missing parents; the ones created, deepest first."""
    base = folder
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise BalanceEnvFileError(f"{base} is not a folder: cannot hold {what} ({folder})")
    if not os.access(base, os.W_OK):
        raise BalanceEnvFileError(f"{base} is not writable: cannot hold {what} ({folder})")
    created = []
    p = folder
    while not p.exists():
        created.append(p)
        p = p.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        if exc.errno in DISK_FULL:
            raise write_error(folder, exc, f"a folder for {what}") from exc
        raise BalanceEnvFileError(f"{folder} cannot be created ({exc.strerror}): cannot hold {what}") from exc
    return created


@contextlib.contextmanager
def folder_lock(folder: str | Path, what: str = "files", hint: str = "") -> Iterator[Path]:
    """Hold the exclusive lock of ``folder`` (created if missing) while the block runs.

    Takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``folder/.lock`` (:data:`LOCK_NAME`) and
    writes this process's pid into it; if another open file holds it, raises
    :class:`~balance_env.errors.BalanceEnvLockedError` at once, naming the folder, the
    holder's pid, ``what`` it writes (e.g. ``"results"``) and ``hint`` (what to do
    instead).  On leaving the block (normally, by an exception or Ctrl-C) the lock file is
    removed and the lock released, and the folders the lock created are removed again if
    they are still empty.  Yields the folder.  A folder that cannot be created or locked
    is a :class:`~balance_env.errors.BalanceEnvFileError`.

    Safe against the lock file being removed under a waiter: after taking the lock, the
    path must still name the locked file, else it is taken again on the new file.  A
    child forked while the lock is held does not keep it (its copy is closed)."""
    if fcntl is None:  # pragma: no cover - not POSIX
        raise BalanceEnvFileError(f"cannot lock {folder}: fcntl.flock is not available on this platform")
    folder = Path(folder)
    lock = folder / LOCK_NAME
    created: list[Path] = []
    fd = -1
    for _ in range(100):
        created += [p for p in _make_folder(folder, what) if p not in created]
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except FileNotFoundError:  # the folder was removed again meanwhile (an empty one given back)
            continue
        except OSError as exc:
            raise BalanceEnvFileError(f"{lock} cannot be opened ({exc.strerror}): cannot lock {folder}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _holder(fd)
            os.close(fd)
            who = f"pid {pid}" if pid is not None else "pid unknown"
            raise BalanceEnvLockedError(
                f"{folder} is locked by another process ({who}) writing {what} there ({lock}); refusing to write "
                f"beside it: wait for it to finish{', ' + hint if hint else ''}", path=folder, pid=pid) from None
        except OSError as exc:
            os.close(fd)
            raise BalanceEnvFileError(f"{lock} cannot be locked ({exc.strerror}): cannot lock {folder}") from exc
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the file was removed (and maybe replaced) after we opened it: take the new one
        fd = -1
    else:  # pragma: no cover - a hundred removals in a row
        raise BalanceEnvFileError(f"cannot lock {folder}: its lock file keeps being removed")
    owner = os.getpid()
    _held.add(fd)
    try:
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{owner}\n{what}\n".encode(), 0)
        except OSError as exc:
            raise write_error(lock, exc, "the folder's lock file") from exc
        yield folder
    finally:
        if os.getpid() == owner:  # not in a forked child that unwinds its copy of this frame
            with contextlib.suppress(OSError):
                os.unlink(lock)  # while still holding the lock; a waiter on the old file retries
            _held.discard(fd)
            with contextlib.suppress(OSError):
                os.close(fd)
            for p in created:  # deepest first; only if still empty
                with contextlib.suppress(OSError):
                    os.rmdir(p)

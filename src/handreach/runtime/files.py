"""Atomic file writes and the run folder's lock.

A reader sees the old file or the whole new one, never a part. Temporary files
are named ``.<name>.<random>.tmp`` beside their target, so that one left by a
killed process can be recognised and removed (``remove_stale_temporaries``).
Every OSError becomes a one-line ``HandreachError`` naming the path.
"""
from __future__ import annotations

import fcntl
import io as _io
import os
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from . import interrupts
from ..errors import HandreachError

TMP_SUFFIX = ".tmp"


class FolderBusy(HandreachError):
    """Another live process holds the folder's lock."""


def write_error(path, exc: OSError, action: str = "write") -> HandreachError:
    """A one-line error for a failed write: the path and the system's reason (disk full, read-only...)."""
    return HandreachError(f"{path}: cannot {action} ({exc.strerror or exc})")


def checked_path(path, what: str = "path") -> Path:
    """``path`` as a Path, refused in one line when the system cannot name it: a part
    longer than the file system allows (255 bytes on most) or a NUL byte."""
    text = os.fspath(path)
    if "\0" in text:
        raise HandreachError(f"{what} {text!r}: contains a NUL byte")
    path = Path(text)
    limit = _name_max(path)
    for part in path.parts:
        if len(os.fsencode(part)) > limit:
            raise HandreachError(f"{what} {_short(text)}: the part {_short(part)} is {len(os.fsencode(part))} bytes "
                                 f"long; the file system allows at most {limit}")
    return path


def _name_max(path: Path) -> int:
    for folder in [path, *path.parents]:
        try:
            return os.pathconf(folder, "PC_NAME_MAX")
        except (OSError, ValueError):
            continue
    return 255


def _short(text: str, keep: int = 40) -> str:
    return repr(text) if len(text) <= keep else repr(text[:keep] + "...")


def atomic_write_bytes(path, data: bytes):
    path = Path(path)
    with interrupts.deferred():   # a Ctrl-C from the command line exits after the write, never inside it
        _write_replacing(path, data)


def _write_replacing(path: Path, data: bytes):
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
        # mkstemp makes the file private (0600); give it the permissions of an ordinary new file.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path, text: str):
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_savez(path, **arrays):
    """``np.savez`` into a temporary file, then renamed into place."""
    buffer = _io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def check_writable(folder, name: str = "--out"):
    """Refuse in one line a ``folder`` (or, not yet made, its nearest existing parent) where no
    file can be created, before hours of work whose results could not be saved there. A file
    is made and removed, as the later writes do: permission bits say nothing to root, nor of a
    read-only mount. ``name``: how the caller spells the folder's argument."""
    if "\0" in os.fspath(folder):
        return   # no path at all: ``checked_path`` names it
    where = Path(folder)
    while not where.exists() and where != where.parent:
        where = where.parent
    if not where.is_dir():
        return   # a file in the way: the caller's own check names it
    try:
        fd, probe = tempfile.mkstemp(prefix=".handreach-write-check.", suffix=TMP_SUFFIX, dir=where)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise HandreachError(f"{name} {folder}: cannot write in {where} ({exc.strerror or exc}); "
                             f"choose a writable folder") from None


def remove_stale_temporaries(folder):
    """Remove the temporary files of atomic writes that a killed process left in ``folder``."""
    for path in Path(folder).glob(f".*{TMP_SUFFIX}"):
        try:
            path.unlink()
        except OSError:
            pass


class FolderLock:
    """An exclusive ``flock`` on ``FOLDER/.lock``, held while one process writes the folder.

    The operating system releases it when its process dies, however it dies, so a
    lock left by a killed process never blocks. The file keeps the holder's
    description so that a refused writer can name it, and is deleted on release
    (one left by a killed process is harmless). (On NFS, Linux maps flock to
    POSIX locks, which work across machines with a lock daemon.)
    """

    NAME = ".lock"

    def __init__(self, folder, purpose: str):
        self.path = Path(folder) / self.NAME
        self.purpose = purpose
        self._fd = None

    def acquire(self):
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise write_error(self.path, exc, "create the lock file") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 500, 0).decode("utf-8", "replace").strip() or "another process"
                os.close(fd)
                raise FolderBusy(f"{self.path.parent} is in use by {holder}; "
                                     f"wait for it to finish or stop it") from None
            # The holder may have unlinked, on release, the file we
            # opened: then our lock guards nothing, and we lock the new file instead.
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        description = (f"{self.purpose} (pid {os.getpid()} on {socket.gethostname()}, "
                       f"since {time.strftime('%Y-%m-%d %H:%M:%S')})")
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, description.encode("utf-8"), 0)
        except OSError:
            pass  # the lock is held all the same; only the description is missing
        self._fd = fd
        return self

    def release(self):
        """Delete the lock file and release the lock (a waiting opener of the deleted
        file notices and retries on a new one: see ``acquire``)."""
        if self._fd is not None:
            try:
                self.path.unlink()
            except OSError:
                pass
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False

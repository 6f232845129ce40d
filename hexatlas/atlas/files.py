"""Writing files safely: atomic replacement with a unique temporary name, and a lock that
keeps a second writer out of a sweep directory.

`atomic_write(path, data)` writes to a temporary file created (O_EXCL, unique name) beside
`path`, flushes it and renames it over `path`: a reader sees the old file or the new one,
never a part; two writers never share a temporary file; a crash leaves at most a stray
`.<name>.*.tmp` file, which readers ignore.
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path

__all__ = ["atomic_write", "DirectoryLock", "DirectoryBusy"]


def atomic_write(path, data: str | bytes, durable: bool = True):
    """Replace `path` by `data` (str: UTF-8 text) atomically; durable: fsync it first (the
    sweep's point files are not: see sweep.store_point)."""
    path = os.fspath(path)
    raw = data.encode() if isinstance(data, str) else bytes(data)
    fd, tmp = _temporary_beside(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


_COUNTER = itertools.count()


def _temporary_beside(path: str):
    """(fd, name) of a new file `.<name>.<pid>.<n>.tmp` beside `path`, created with O_EXCL
    (unique among processes by the pid, within one by the counter; a name left by a crashed
    process of the same pid is skipped).  Mode 0666 less the umask, as open() gives, where
    tempfile.mkstemp's 0600 left every output readable by its owner only; and without
    mkstemp's random names, which cost a sweep's writing process ~0.3 ms per file."""
    head, name = os.path.split(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(1000):
        tmp = os.path.join(head, f".{name}.{os.getpid()}.{next(_COUNTER)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {path}")


class DirectoryBusy(RuntimeError):
    """Another process holds the lock of a directory."""


class DirectoryLock:
    """An exclusive, non-blocking lock on DIR/.lock (flock: released by the kernel when
    the holder exits, kill -9 included, so a stale lock never blocks a rerun)."""

    def __init__(self, directory, what: str = "sweep"):
        self.path = Path(directory) / ".lock"
        self.what = what
        self.fd = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:      # no flock (Windows): no protection, as before
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise DirectoryBusy(f"{self.path.parent} is in use by another {self.what} (pid {holder}); "
                                "wait for it to finish or choose another --out") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)        # releases the flock
            self.fd = None
        return False

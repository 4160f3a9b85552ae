"""Whole files and whole folders: how every writer of mcsynth puts its output on disk.

A reader (a person, ``mcsynth check``, ``catkin_make``) must see either the
previous output or the new one, never a mix, and an interrupted run must
leave no temp file behind.  This module owns the three pieces that give that:

* :func:`write_bytes` / :func:`write_text`: one file through a temp file in
  the same folder and a rename;
* :class:`FolderWrite`: a folder built in a temp sibling (``.DIR.tmp-XXXX``)
  and renamed over ``DIR`` at the end, under a lock file (``.DIR.lock``,
  ``fcntl.flock``) that stops a second concurrent writer;
* the registry of temp paths this process has made and not yet renamed or
  removed (:func:`remove_temps`), and critical sections (:func:`critical`)
  in which a signal handler's action waits (:func:`when_safe`).  The library
  installs no handler; the CLI's handler turns SIGINT/SIGTERM into an
  exception raised outside critical sections (so ``finally`` blocks remove
  the temp folder) and calls :func:`remove_temps` before it exits.

New files and folders follow the umask (``mkstemp`` and ``mkdtemp`` make
them 0600 and 0700): ``0o666 & ~umask`` and ``0o777 & ~umask``.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Literal

from mcsynth.errors import McsynthError

__all__ = ["write_bytes", "write_text", "FolderWrite", "FolderLock", "file_mode", "dir_mode",
           "umask", "remove_temps", "temp_paths", "critical", "when_safe"]


# ---------------------------------------------------------------- umask

_umask_lock = threading.Lock()


def umask() -> int:
    """The process's umask, read without changing it (``/proc``) where the system allows.

    ``os.umask`` can only be read by setting it, which races with a thread
    creating a file at that moment (the design writer runs in a thread).
    """
    try:
        with open("/proc/self/status", "rb") as fh:
            for line in fh:
                if line.startswith(b"Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_lock:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file."""
    return 0o666 & ~umask()


def dir_mode() -> int:
    """The mode ``mkdir`` gives a new folder."""
    return 0o777 & ~umask()


# ---------------------------------------------------------------- temp registry, critical sections

# temp path -> pid of the process that made it (a forked child inherits the
# dict but must not remove its parent's paths)
_temps: dict[str, int] = {}
_local = threading.local()


def _track(path: str | Path) -> None:
    _temps[str(path)] = os.getpid()


def _untrack(path: str | Path) -> None:
    _temps.pop(str(path), None)


def temp_paths() -> list[str]:
    """The temp files and folders this process has made and not yet renamed or removed."""
    pid = os.getpid()
    return [p for p, owner in list(_temps.items()) if owner == pid]


def remove_temps() -> list[str]:
    """Remove every tracked temp path of this process; returns those that were there.

    Safe to call from a signal handler: it takes no lock (a dict's single
    operations are atomic under the GIL).
    """
    removed = []
    for p in temp_paths():
        try:
            if os.path.isdir(p) and not os.path.islink(p):
                shutil.rmtree(p, ignore_errors=True)
            else:
                os.unlink(p)
            removed.append(p)
        except FileNotFoundError:
            pass
        except OSError:
            continue
        _temps.pop(p, None)
    return removed


@contextmanager
def critical() -> Iterator[None]:
    """A few system calls that must not be split by an exception from a signal handler.

    Inside, :func:`when_safe` keeps the handler's action for the end of the
    outermost section (in the thread that runs handlers, the main thread).
    """
    depth = getattr(_local, "depth", 0)
    _local.depth = depth + 1
    try:
        yield
    finally:
        _local.depth = depth
        pending = getattr(_local, "pending", None)
        if depth == 0 and pending is not None:
            _local.pending = None
            pending()


def when_safe(action: Callable[[], None]) -> None:
    """Run ``action`` now, or at the end of the critical section the caller's thread is in.

    Meant for a signal handler whose action raises (the handler runs in the
    main thread, between two bytecodes of whatever it was doing).
    """
    if getattr(_local, "depth", 0):
        _local.pending = action
    else:
        action()


# ---------------------------------------------------------------- files

def _mode_for(path: Path) -> int:
    """An existing file keeps its mode; a new one gets the umask's."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return file_mode()


def write_bytes(path: str | Path, data: bytes | bytearray | memoryview, *,
                mode: int | None = None, parents: bool = True) -> None:
    """Write ``data`` to ``path`` through a temp file in the same folder and a rename.

    The folder is created if missing (unless ``parents`` is false).  An error, or an exception from a
    signal, leaves ``path`` as it was and no temp file.  ``mode``: the
    file's mode (default: an existing file's, else the umask's).
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if parents:
        folder.mkdir(parents=True, exist_ok=True)
    tmp: str | None = None
    try:
        with critical():
            fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=folder)
            _track(tmp)
            fh = os.fdopen(fd, "wb")
        with fh:
            fh.write(data)
            os.fchmod(fh.fileno(), _mode_for(p) if mode is None else mode)
        with critical():
            os.replace(tmp, p)
            _untrack(tmp)
    except BaseException:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            _untrack(tmp)
        raise


def write_text(path: str | Path, text: str, *, mode: int | None = None,
               parents: bool = True) -> None:
    """:func:`write_bytes` of ``text`` in UTF-8."""
    write_bytes(path, text.encode("utf-8"), mode=mode, parents=parents)


# ---------------------------------------------------------------- lock

class FolderLock:
    """An exclusive ``flock`` on ``.NAME.lock`` beside the folder ``NAME``.

    Taken without waiting: a second writer of the same folder gets a
    :class:`McsynthError` naming the holder's pid.  The lock file is removed
    on release; a taker checks that the file it locked is still the one at
    that path (a releaser may have removed it in between), so removing it
    races with no one.  A killed holder's lock is freed by the kernel; the
    file it leaves is taken over by the next writer.
    """

    def __init__(self, target: str | Path, label: str | None = None) -> None:
        t = Path(target)
        self.target = t
        self.label = str(target) if label is None else label
        self.path = t.parent / f".{t.name}.lock"
        self.fd: int | None = None

    def acquire(self) -> "FolderLock":
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise McsynthError(f"cannot create directory {Path(self.label).parent}: "
                               f"{e.strerror or e}") from None
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, file_mode())
            except OSError as e:
                raise McsynthError(f"cannot write {self.label}: {e.strerror or e}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                holder = _read_pid(fd)
                os.close(fd)
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise McsynthError(
                        f"cannot write {self.label}: another mcsynth process"
                        + (f" (pid {holder})" if holder else "") + " is writing it") from None
                raise McsynthError(f"cannot lock {self.label}: {e.strerror or e}") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # removed by its releaser between our open and flock: take the new one
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd
        _track(self.path)  # a hard exit removes it too (the kernel frees the lock itself)
        return self

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        _untrack(self.path)
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None
    except OSError:
        return None


# ---------------------------------------------------------------- folders

class FolderWrite:
    """Build a folder in a temp sibling and put it in place of ``target`` at :meth:`commit`.

    ::

        with FolderWrite(out, owns=NAMES.__contains__) as fw:   # locks out, checks it
            ...                                                  # (long work: still locked)
            write_text(fw.begin() / "a.txt", ...)                # .out.tmp-XXXX/a.txt
            fw.commit()                                          # out is the new folder

    Leaving the ``with`` without :meth:`commit` (an error, a signal) removes
    the temp folder and leaves ``target`` as it was.

    ``owns(name)`` says whether a top-level entry of an existing ``target``
    is one this writer makes.  When every entry is, ``target`` is replaced
    whole (``whole`` below), so no stale file survives.  Otherwise
    ``foreign`` decides: ``"refuse"`` raises a :class:`McsynthError` at
    ``__enter__``, before any work; ``"keep"`` replaces the entries this run
    writes one by one (each with a rename, all in one critical section),
    removes the owned ones it does not write, and leaves the others alone (a
    catkin workspace's ``src`` holding other packages).  ``"keep"`` also
    goes entry by entry when ``target`` holds the current folder, which a
    whole swap would move away.

    ``whole`` commit, for an existing ``target``:

    1. rename ``target`` to ``.NAME.old-XXXX``;
    2. rename ``.NAME.tmp-XXXX`` to ``target``;
    3. remove ``.NAME.old-XXXX``.

    Steps 1-2 run in a :func:`critical` section, so SIGINT/SIGTERM (through
    the CLI's handler) act before step 1 (the old folder stays) or after 2
    (the new one is in place).  A crash (SIGKILL, power loss) leaves:
    before 1, ``target`` old and a temp sibling; between 1 and 2, no
    ``target``, the old folder as ``.NAME.old-*`` and the new one, complete,
    as ``.NAME.tmp-*``; after 2, the new ``target`` and maybe the old one
    as ``.NAME.old-*``.  The next writer of ``target``, holding the lock,
    renames a lone ``.NAME.old-*`` back to ``target`` and removes the
    other siblings (:meth:`_recover`).
    """

    def __init__(self, target: str | Path, owns: Callable[[str], bool] = lambda name: True, *,
                 foreign: Literal["refuse", "keep"] = "refuse") -> None:
        # the real path: "." has a name and a parent, a symlink's folder is the one replaced
        t = Path(os.path.realpath(target))
        if t == t.parent:
            raise McsynthError(f"refusing to replace {target}: it is the root folder")
        self.target = t
        self.label = str(target)
        self.owns = owns
        self.foreign = foreign
        self.lock = FolderLock(t, label=self.label)
        self.tmp: Path | None = None
        self.committed = False

    def __enter__(self) -> "FolderWrite":
        self.lock.acquire()
        try:
            self._recover()
            self._check()
        except OSError as e:
            self.lock.release()
            raise McsynthError(f"cannot write {self.label}: {e.strerror or e}") from None
        except BaseException:
            self.lock.release()
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:
        try:
            if self.tmp is not None and not self.committed:
                shutil.rmtree(self.tmp, ignore_errors=True)
                _untrack(self.tmp)
                self.tmp = None
        finally:
            self.lock.release()
        if isinstance(exc, OSError) and exc.filename is not None and not self.committed:
            # a file of the folder (not stdout): name the folder the user gave, not the temp one
            raise McsynthError(f"cannot write {self.label}: {exc.strerror or exc}") from None

    def _check(self) -> None:
        t = self.target
        if t.exists() and not t.is_dir():
            raise McsynthError(f"cannot write {self.label}: it exists and is not a directory")
        if self.foreign == "refuse":
            if _holds_cwd(t):
                raise McsynthError(f"refusing to replace {self.label}: it holds the current folder")
            foreign = self._foreign()
            if foreign:
                shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
                raise McsynthError(f"refusing to replace {self.label}: it holds {shown}, which mcsynth "
                                   "does not write there (use a new or empty folder)")

    def _foreign(self) -> list[str]:
        try:
            return sorted(e for e in os.listdir(self.target) if not self.owns(e))
        except FileNotFoundError:
            return []

    def _siblings(self, kind: str) -> list[Path]:
        prefix = f".{self.target.name}.{kind}-"
        try:
            return [self.target.parent / e for e in os.listdir(self.target.parent)
                    if e.startswith(prefix)]
        except OSError:
            return []

    def _recover(self) -> None:
        """Undo what a killed writer of ``target`` left (see the class docstring)."""
        old = self._siblings("old")
        if not os.path.lexists(self.target) and len(old) == 1 and old[0].is_dir():
            os.rename(old[0], self.target)
            old = []
        for p in old + self._siblings("tmp"):
            shutil.rmtree(p, ignore_errors=True)

    def begin(self) -> Path:
        """The temp folder to write into (made on the first call)."""
        if self.tmp is None:
            with critical():
                tmp = tempfile.mkdtemp(prefix=f".{self.target.name}.tmp-", dir=self.target.parent)
                _track(tmp)
                self.tmp = Path(tmp)
            os.chmod(tmp, dir_mode())
        return self.tmp

    def commit(self) -> None:
        """Put the temp folder's content in place of ``target`` (see the class docstring)."""
        src = self.begin()
        t = self.target
        entries = os.listdir(t) if t.is_dir() else None
        if entries is not None and self.foreign == "keep" and (
                _holds_cwd(t) or any(not self.owns(e) for e in entries)):
            self._commit_entries(src, entries)
        else:
            _replace(src, t)
        _untrack(src)
        self.committed = True
        self.tmp = None

    def _commit_entries(self, src: Path, entries: list[str]) -> None:
        t = self.target
        new = sorted(os.listdir(src))
        with critical():  # a signal acts before the first entry or after the last
            for e in entries:
                if self.owns(e) and e not in new:
                    _remove(t / e)
            for e in new:
                _replace(src / e, t / e, away=src)
        shutil.rmtree(src, ignore_errors=True)


def _holds_cwd(folder: Path) -> bool:
    """Whether the current folder is ``folder`` or inside it (a swap would move it away)."""
    try:
        cwd = Path(os.path.realpath(os.getcwd()))
    except OSError:
        return False
    return cwd == folder or folder in cwd.parents


def _replace(src: Path, dst: Path, away: Path | None = None) -> None:
    """Rename ``src`` to ``dst``; an existing folder ``dst`` is first renamed away.

    ``away``: the folder for the old ``dst`` (default: ``dst``'s own, as
    ``.NAME.old-XXXX``), removed after the swap.
    """
    if not (dst.is_dir() and not dst.is_symlink()):
        with critical():
            os.replace(src, dst)
        return
    with critical():
        old = Path(tempfile.mkdtemp(prefix=f".{dst.name}.old-", dir=away or dst.parent))
        _track(old)
    try:
        with critical():
            os.replace(dst, old)      # a folder may be renamed over an empty one
            try:
                os.rename(src, dst)
            except BaseException:
                os.replace(old, dst)  # put the old one back
                raise
    finally:
        shutil.rmtree(old, ignore_errors=True)
        _untrack(old)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    else:
        p.unlink(missing_ok=True)

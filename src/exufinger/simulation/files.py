"""Writing results so that a reader never sees half of one: single files replaced atomically, and
multi-file results (a folder) replaced as a whole.

A single file is written to a temporary file beside it and moved into place (:func:`replace_atomically`).
A folder of results (``reproduce``, ``sweep``) is written into a fresh sibling folder on the same file
system and swapped in for the old one (:class:`ResultFolder`): with Linux's ``renameat2(RENAME_EXCHANGE)``
the swap is one atomic step; elsewhere it is three renames, with a moment in which the folder is missing
and a rollback if one fails. Whatever interrupts the writing (an error, a full disk, SIGINT, SIGTERM
handled by the command line) leaves the previous complete folder and no temporary file or folder. Where
no sibling can be made (the folder is a mount point, or its parent is not writable) the files are
replaced one by one inside it instead, each atomically. A folder is only replaced if everything in it is
something the command writes: a folder holding other files is refused before any work starts.
"""

from __future__ import annotations

import ctypes
import errno
import fnmatch
import os
import shutil
import signal
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any, Callable, Iterable


def _read_umask() -> int:
    """The process umask, read without changing it where Linux shows it (/proc), else set and restored."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


UMASK = _read_umask()
FILE_MODE = 0o666 & ~UMASK
"""Permissions of written files: what open() would give (mkstemp alone makes them private, 0600)."""
FOLDER_MODE = 0o777 & ~UMASK


def writable_target(path: str | Path) -> Path:
    """Where a result file ``path`` is written: itself, or the file a symbolic link points to (the link
    stays). OSError naming ``path`` if it exists and is not a regular file (a folder, a FIFO, a device:
    replacing it would destroy it)."""
    path = Path(path)
    real = Path(os.path.realpath(path)) if path.is_symlink() else path
    if path.is_symlink() and not real.parent.is_dir():
        raise OSError(errno.ENOENT, f"a symbolic link into a folder that does not exist ({real.parent})", str(path))
    if real.exists() and not real.is_file():
        raise OSError(errno.EEXIST, "exists and is not a regular file (give a file name)", str(path))
    return real


def replace_atomically(path: str | Path, write: Callable[[str], Any]) -> Path:
    """Call ``write(tmp)`` for a temporary file beside ``path`` (same suffix, so writers that go by the suffix
    work), give it normal permissions and move it into place; on any failure ``path`` is left untouched."""
    path = Path(path)
    target = writable_target(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem[:100]}.", suffix=target.suffix or ".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None  # the user's name, not tmp's
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return replace_atomically(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return replace_atomically(path, lambda tmp: Path(tmp).write_bytes(data))


FIGURE_DPI = 110
"""Resolution [dots per inch] of the figures the commands write."""


def save_figure(fig: Any, path: str | Path, dpi: int = FIGURE_DPI) -> Path:
    """Save a matplotlib figure to ``path`` atomically (the format follows the suffix)."""
    return replace_atomically(path, lambda tmp: fig.savefig(tmp, dpi=dpi))


def figure_png(fig: Any, dpi: int = FIGURE_DPI) -> bytes:
    """A matplotlib figure as PNG bytes (what :func:`save_figure` writes to a .png file), then closed."""
    import io

    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    plt.close(fig)
    return buffer.getvalue()


class OutputFolderError(ValueError):
    """A result folder cannot be replaced: it holds files the command does not write, or is no folder."""


WRITE_PROBE_PREFIX = ".exufinger-write-test."
"""Name prefix of the empty file a command creates and removes at once to check that its output folder is
writable (exufinger.cli.common.check_writable). Another command's probe is never foreign: commands run
concurrently into one folder."""


def foreign_entries(folder: Path, patterns: Iterable[str]) -> list[str]:
    """Everything in ``folder``, at any depth, that is not a result: relative paths matching none of
    ``patterns`` (fnmatch on the whole relative path, e.g. 'runs/*.csv'; a sub-folder counts as a result
    if a pattern lies inside it and so does all it holds) and not a write probe (:data:`WRITE_PROBE_PREFIX`)
    at the top. Sorted; [] if ``folder`` does not exist."""
    if not folder.exists():
        return []
    if not folder.is_dir():
        raise OutputFolderError(f"{folder}: exists and is not a folder")
    pats = list(patterns)
    out = []
    for root, dirs, files in os.walk(folder):
        base = Path(root).relative_to(folder)
        for name in sorted(dirs):
            rel = (base / name).as_posix()
            if Path(root, name).is_symlink() or not any(p.startswith(rel + "/") for p in pats):
                out.append(rel + "/")
                dirs.remove(name)  # not descended into: reported as a whole
        for name in files:
            rel = (base / name).as_posix()
            if rel.startswith(WRITE_PROBE_PREFIX):
                continue
            if (
                Path(root, name).is_symlink()
                or not Path(root, name).is_file()
                or not any(fnmatch.fnmatch(rel, p) for p in pats)
            ):
                out.append(rel)
    return sorted(out)


RENAME_EXCHANGE = 2
"""renameat2 flag: swap two paths atomically (Linux 3.15+, glibc 2.28+)."""
AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` in one step; False where the system cannot (then nothing changed)."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError, TypeError):  # no renameat2 (older glibc, macOS) or no C library (Windows)
        return False
    if renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _swap_in(new: Path, target: Path) -> None:
    """Put the folder ``new`` at ``target``; the previous ``target`` ends up at ``new`` (or is gone)."""
    while True:
        if not target.exists():
            try:
                os.rename(new, target)  # an empty target folder is replaced too
                return
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
                continue  # another writer got there first: exchange with its folder
        if _exchange(new, target):
            return
        old = Path(tempfile.mkdtemp(prefix=f".{target.name[:100]}.old.", dir=target.parent))
        os.rmdir(old)
        os.rename(target, old)
        try:
            os.rename(new, target)
        except BaseException:
            os.rename(old, target)  # roll back: the previous folder stays where it was
            raise
        os.rename(old, new)
        return


class ResultFolder:
    """``with ResultFolder(target, patterns, command) as folder:`` write every file of a result into
    ``folder`` (a fresh sibling of ``target``); on leaving without an exception it replaces ``target`` as a
    whole, on any exception (including KeyboardInterrupt) it is removed and ``target`` stays as it was.

    ``patterns``: fnmatch patterns of everything the command writes; a ``target`` holding anything else is
    refused with :class:`OutputFolderError` on entering, before any work."""

    def __init__(self, target: str | Path, patterns: Iterable[str], command: str):
        self.target = Path(target)
        self.real = Path(os.path.realpath(self.target))
        """The folder replaced: ``target``, or where a symbolic link ``target`` points (the link stays)."""
        self.patterns = tuple(patterns)
        self.command = command
        self.folder: Path | None = None

    def check(self) -> None:
        """Raise :class:`OutputFolderError` if ``target`` cannot be replaced as a whole."""
        cwd = Path(os.path.realpath(Path.cwd()))
        if self.real == cwd or self.real in cwd.parents:
            raise OutputFolderError(
                f"{self.target}: is the current folder or contains it; `exufinger {self.command}` replaces its "
                f"output folder as a whole, so give a sub-folder, e.g. --out {self.command}-out"
            )
        own = self.folder.name if self.folder is not None else None  # the in-place fallback's own folder
        foreign = [f for f in foreign_entries(self.real, self.patterns) if f.split("/")[0] != own]
        if foreign:
            shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
            raise OutputFolderError(
                f"{self.target}: holds files `exufinger {self.command}` does not write ({shown}); it replaces "
                f"its output folder as a whole, so give a new or empty folder, or one it wrote before"
            )

    def __enter__(self) -> Path:
        self.check()
        parent = self.real.parent
        parent.mkdir(parents=True, exist_ok=True)
        self.in_place = not _sibling_possible(self.real)
        where = self.real if self.in_place else parent
        if self.in_place:
            self.real.mkdir(exist_ok=True)
        # a signal here waits until the folder is known, and then removes it
        self.folder = None
        try:
            with _interrupts_held():
                self.folder = Path(tempfile.mkdtemp(prefix=f".{self.real.name[:100]}.new.", dir=where))
                os.chmod(self.folder, FOLDER_MODE)
        except BaseException:
            if self.folder is not None:
                shutil.rmtree(self.folder, ignore_errors=True)
            raise
        return self.folder

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        assert self.folder is not None
        if kind is None:
            try:
                self.check()
            except BaseException:
                shutil.rmtree(self.folder, ignore_errors=True)
                raise
        # the swap and the removal of what it leaves (the new folder after a failure, or the old one) are
        # not interrupted halfway: a signal waits until both are done
        with _interrupts_held():
            try:
                if kind is None:
                    if self.in_place:
                        _replace_files(self.folder, self.real, self.patterns)
                    else:
                        _swap_in(self.folder, self.real)
            finally:
                shutil.rmtree(self.folder, ignore_errors=True)


def _sibling_possible(target: Path) -> bool:
    """True if a folder made beside ``target`` can be renamed onto it: the parent is writable and on the
    same file system as ``target`` (not so for a mount point, e.g. a container's volume)."""
    parent = target.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        return False
    return not target.exists() or os.stat(target).st_dev == os.stat(parent).st_dev


def _replace_files(new: Path, target: Path, patterns: tuple[str, ...]) -> None:
    """The fallback of a folder that cannot be swapped: move each new file into ``target`` (each rename
    atomic), then remove the previous result's files the new set does not have."""
    written = set()
    for path in sorted(new.rglob("*")):
        rel = path.relative_to(new)
        if path.is_dir():
            (target / rel).mkdir(exist_ok=True)
            continue
        os.replace(path, target / rel)
        written.add(rel.as_posix())
    for root, _, files in os.walk(target):
        for name in files:
            name_rel = (Path(root) / name).relative_to(target).as_posix()
            if name_rel not in written and any(fnmatch.fnmatch(name_rel, p) for p in patterns):
                os.unlink(Path(root) / name)


class _interrupts_held:
    """SIGINT, SIGTERM, SIGHUP and SIGQUIT wait until the folder work is done: blocked for this thread where the
    system can (delivered right after), and in any case deferred for the command line's handlers."""

    SIGNALS = {signal.SIGINT, *(getattr(signal, n) for n in ("SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, n))}

    def __enter__(self) -> None:
        from exufinger.simulation import interrupts

        self.deferred = interrupts.deferred()
        self.deferred.__enter__()
        self.previous = (
            signal.pthread_sigmask(signal.SIG_BLOCK, self.SIGNALS) if hasattr(signal, "pthread_sigmask") else None
        )

    def __exit__(self, *exc: Any) -> None:
        if self.previous is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self.previous)
        self.deferred.__exit__(*exc)

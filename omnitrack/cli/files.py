"""Atomic file writes: a file the package writes is replaced whole, or not at all.

:class:`AtomicFile` writes into a hidden temporary file in the target's own directory
(``.NAME.XXXXXXXX.tmp``), flushes it to the disk (``fsync``) and renames it onto ``NAME``
(:func:`os.replace`) only when everything was written. Whatever goes wrong before that (a full
disk, a file size limit, an exception, Ctrl-C, SIGTERM), the temporary file is removed and an
existing ``NAME`` keeps its previous bytes; a reader never sees a half-written file. A process
killed outright (SIGKILL, a power cut) may leave the hidden temporary file behind, never a partial
``NAME``.

:meth:`AtomicFile.prepare` creates the temporary file at once, before any work: it proves that
the directory takes a new file, and the later write goes into that same file.

Only regular files are ever replaced. An existing target that is a directory, a device
(``/dev/null``, ``/dev/full``), a FIFO or a socket, or a symbolic link to one, is refused up front
with :class:`TargetError` (a rename onto a device node would replace the node itself, and root
may do that). A symbolic link to a regular file is followed: its target is replaced, the link
stays. The new file gets the permission bits a plain ``open(path, "w")`` would give
(``0o666 & ~umask``) or, when it replaces a file, that file's mode (and, where allowed, its
owner and group). An existing file that is not writable (:func:`os.access`) is refused as a plain
``open`` would refuse it. A file with several hard links is replaced under this name only.

Examples
--------
>>> import os, tempfile
>>> folder = tempfile.mkdtemp()
>>> path = os.path.join(folder, "out.csv")
>>> with AtomicFile(path, "w", encoding="utf-8") as handle:
...     _ = handle.write("a,b\\n1,2\\n")
>>> open(path).read()
'a,b\\n1,2\\n'
>>> with AtomicFile(path, "w") as handle:       # an exception: the file keeps its bytes
...     _ = handle.write("half")
...     raise RuntimeError("failed mid-write")
Traceback (most recent call last):
...
RuntimeError: failed mid-write
>>> open(path).read(), os.listdir(folder)
('a,b\\n1,2\\n', ['out.csv'])
>>> AtomicFile("/dev/null", "w", label="--out").prepare()
Traceback (most recent call last):
...
omnitrack.cli.files.TargetError: cannot write --out '/dev/null': it is a character device, expected a regular file
"""
from __future__ import annotations

import contextlib
import errno
import os
import secrets
import signal
import stat
import threading
import weakref

__all__ = ["AtomicFile", "TargetError", "check_target", "describe", "kind_of"]

# What an existing target is, when it is not a regular file.
_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))

# Longest part of the target's name kept in the temporary name (NAME_MAX is 255 on most systems).
_NAME_KEPT = 200


class TargetError(OSError):
    """An existing target that is not a regular file (a directory, a device, a FIFO, ...).

    It is refused before anything is written and never replaced; the message names it (with the
    label, e.g. the command-line option) and says what was expected; ``kind`` says what it is
    (``"a character device"``, ...).
    """

    kind = "not a regular file"


def describe(path, label: str | None = None) -> str:
    """``"--out 'x.csv'"``: the label (if any) and the quoted path, as messages name a target.

    >>> describe("x.csv", "--out"), describe("x.csv")
    ("--out 'x.csv'", "'x.csv'")
    """
    path = os.fspath(path)
    return f"{label} {path!r}" if label else repr(path)


def kind_of(mode: int) -> str:
    """What a file of mode ``mode`` (``os.stat``'s ``st_mode``) is, in words: "a directory", ...

    >>> import stat
    >>> kind_of(stat.S_IFDIR)
    'a directory'
    """
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def check_target(path, label: str | None = None) -> str:
    """The path a write of ``path`` replaces; refuses a target that must not be replaced.

    Returns ``path`` itself or, for a symbolic link, the file it points to (a link to a file not
    yet there: the file to create). Raises :class:`TargetError` for an existing target that is
    not a regular file, :class:`PermissionError` for an existing file that is not writable, and
    the :class:`OSError` of :func:`os.stat` for a path that cannot be looked up (a loop of links,
    a file where a directory was expected, ...).

    >>> check_target("/dev/full", "--csv")
    Traceback (most recent call last):
    ...
    omnitrack.cli.files.TargetError: cannot write --csv '/dev/full': it is a character device, expected a regular file
    """
    path = os.fspath(path)
    try:
        status = os.stat(path)
    except FileNotFoundError:
        status = None          # a new file (or a dangling link: the file it names is created)
    link = os.path.islink(path)
    if status is not None:
        if not stat.S_ISREG(status.st_mode):
            through = " (through a symbolic link)" if link else ""
            error = TargetError(f"cannot write {describe(path, label)}: it is {kind_of(status.st_mode)}{through}, "
                                "expected a regular file")
            error.kind = kind_of(status.st_mode) + through
            raise error
        if not os.access(path, os.W_OK):
            error = PermissionError(f"cannot write {describe(path, label)}: permission denied (the file is "
                                    "not writable)")
            error.errno, error.strerror = errno.EACCES, "permission denied (the file is not writable)"
            raise error
    return os.path.realpath(path) if link else path


# --------------------------------------------------------------------------- signals
_DEFERRED = threading.local()


@contextlib.contextmanager
def _signals_deferred():
    """Hold SIGINT and SIGTERM back for the duration (the main thread only; elsewhere a no-op).

    A signal that arrives meanwhile is delivered again once the block is done, to the handler
    that was in place, so Ctrl-C between a rename and its bookkeeping cannot leave a stray
    temporary file or a wrong account of what was written.
    """
    if getattr(_DEFERRED, "active", False) or threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = {}

    def record(signum, frame):
        caught.append(signum)

    for signum in (signal.SIGINT, getattr(signal, "SIGTERM", None)):
        if signum is None:
            continue
        handler = signal.getsignal(signum)
        if handler is None or handler == signal.SIG_IGN:   # not Python's to hold back, or ignored
            continue
        try:
            signal.signal(signum, record)
        except (ValueError, OSError):
            continue
        previous[signum] = handler
    _DEFERRED.active = True
    try:
        yield
    finally:
        _DEFERRED.active = False
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(caught):
            signal.raise_signal(signum)


def _remove(name: str) -> None:
    try:
        os.unlink(name)
    except FileNotFoundError:
        pass


def _copy_owner_and_mode(fd: int, status: os.stat_result) -> None:
    """Give the new file the owner, group and mode of the file it replaces (owner: where allowed)."""
    if hasattr(os, "fchown"):
        own = os.fstat(fd)
        if (own.st_uid, own.st_gid) != (status.st_uid, status.st_gid):
            try:
                os.fchown(fd, status.st_uid, status.st_gid)
            except OSError:     # only root may give a file away; the mode is still copied
                pass
    if hasattr(os, "fchmod"):
        os.fchmod(fd, stat.S_IMODE(status.st_mode))


def _sync_directory(directory: str) -> None:
    """Flush the directory entry of a rename to the disk (best effort: not every system can)."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# --------------------------------------------------------------------------- the writer
class AtomicFile:
    """A context manager that writes ``path`` atomically: ``with AtomicFile(path) as handle: ...``.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write (its directory must exist).
    mode : {"w", "wt", "wb"}
        Text or binary, as for :func:`open`; the file always starts empty.
    encoding, newline
        As for :func:`open` (text mode only).
    label : str, optional
        How messages name the target, e.g. the command-line option ``"--out"``.

    Notes
    -----
    ``with`` yields the open temporary file. Leaving the block normally flushes it, ``fsync``\\ s it
    and renames it onto the target (:meth:`commit`); leaving it by any exception, including
    :class:`KeyboardInterrupt` and :class:`SystemExit`, removes it (:meth:`discard`) and the
    exception goes on. :meth:`prepare` creates the temporary file ahead of the ``with`` (it is
    called by ``with`` otherwise); a prepared file that is never committed should be discarded,
    and is removed when the object is garbage-collected or the interpreter exits.

    Attributes
    ----------
    target : str
        The file that is replaced (``path``, or the file a symbolic link points to); set by
        :meth:`prepare`.
    temporary : str or None
        The temporary file, while there is one.
    existed : bool or None
        Whether the target existed when the temporary file was created.
    committed : bool
        Whether the target has been replaced.
    """

    def __init__(self, path, mode: str = "w", *, encoding: str | None = None, newline: str | None = None,
                 label: str | None = None):
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError(f"`path` must be a path, got {path!r}.")
        if mode not in ("w", "wt", "wb"):
            raise ValueError(f"`mode` must be 'w', 'wt' or 'wb', got {mode!r}.")
        if mode == "wb" and (encoding is not None or newline is not None):
            raise ValueError("`encoding` and `newline` apply to text mode only.")
        self.path = os.fspath(path)
        self.mode, self.encoding, self.newline, self.label = mode, encoding, newline, label
        self.target = None
        self.temporary = None
        self.file = None
        self.existed = None
        self.committed = False
        self._finalizer = None

    def __repr__(self):
        state = "committed" if self.committed else ("prepared" if self.file is not None else "not prepared")
        return f"AtomicFile({self.path!r}, {self.mode!r}, {state})"

    @property
    def name(self) -> str:
        """How messages name the target: the label and the quoted path."""
        return describe(self.path, self.label)

    def prepare(self) -> "AtomicFile":
        """Create and open the temporary file now (once); returns ``self``.

        Raises :class:`TargetError` for a target that is not a regular file and the
        :class:`OSError` of creating the file (e.g. :class:`PermissionError` for a directory that
        takes no new file). Nothing is left behind when it raises.
        """
        if self.committed:
            raise ValueError(f"{self.name} has been written already; make a new AtomicFile")
        if self.file is not None:
            return self
        target = check_target(self.path, self.label)
        try:
            status = os.stat(target)
        except FileNotFoundError:
            status = None
        directory, base = os.path.split(target)
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
        with _signals_deferred():
            for _ in range(100):
                name = os.path.join(directory, f".{base[:_NAME_KEPT]}.{secrets.token_hex(4)}.tmp")
                try:
                    fd = os.open(name, flags, 0o666)    # the umask applies, as for open(path, "w")
                    break
                except FileExistsError:
                    continue
            else:
                raise FileExistsError(f"cannot create a temporary file for {self.name} in {directory or '.'!r}")
            try:
                if status is not None:
                    _copy_owner_and_mode(fd, status)
                handle = os.fdopen(fd, self.mode, encoding=self.encoding, newline=self.newline)
            except BaseException:
                os.close(fd)
                _remove(name)
                raise
            self.target, self.temporary, self.file, self.existed = target, name, handle, status is not None
            self._finalizer = weakref.finalize(self, _remove, name)
        return self

    def commit(self) -> None:
        """Flush and ``fsync`` the temporary file and rename it onto the target.

        On any failure the temporary file is removed and the error raised; the target is then as
        it was. A second call does nothing.
        """
        if self.committed:
            return
        if self.file is None:
            raise ValueError(f"{self.name} has no temporary file; call prepare() first")
        with _signals_deferred():
            try:
                self.file.flush()
                os.fsync(self.file.fileno())
                self.file.close()
                check_target(self.target, self.label)   # it may have become something else meanwhile
                os.replace(self.temporary, self.target)
            except BaseException:
                self._drop()
                raise
            self.committed = True
            self._finalizer.detach()
            self.file = self.temporary = None
        _sync_directory(os.path.dirname(self.target) or ".")

    def discard(self) -> None:
        """Remove the temporary file, if there is one and the target has not been replaced."""
        if not self.committed and self.file is not None:
            with _signals_deferred():
                self._drop()

    def _drop(self) -> None:
        # Unlinked first: closing a text file flushes its buffer, into a file no longer there.
        _remove(self.temporary)
        try:
            self.file.close()
        except OSError:
            pass
        self._finalizer.detach()
        self.file = self.temporary = None

    def __enter__(self):
        self.prepare()
        return self.file

    def __exit__(self, exc_type, exc, traceback):
        if exc_type is None:
            self.commit()
        else:
            self.discard()
        return False

"""Writing results: a command's files appear together or not at all (SPEC sec. 5).

The mechanism, used by every command (the CLI's error path opens one :class:`ResultSet` per
command run, ``bench.cli.common.handles_input_errors``):

1. **Stage.** Every file goes first to a temporary name beside its final place,
   ``.<name>.<random>.tmp<suffix>`` in the same folder (same file system, so the final move is
   a rename). The writers here (:func:`atomic_write_text`, :func:`write_json`,
   :func:`atomic_write_bytes_from`, :func:`save_figure`) and ``bench.records.rrd.recording``
   all stage into the active result set. Nothing in place changes while the command computes
   or writes, so an error, a full disk (ENOSPC while writing a temporary) or a signal leaves
   the previous result as it was.
2. **Commit**, only once every file of the set is complete: each temporary is flushed to disk
   (``fsync``), then all are renamed into place one after the other, then the folders are
   synced. Signals (SIGINT, SIGTERM) are deferred for the whole commit (microseconds: renames
   only), so no signal can land between two renames; a signal that arrives then is acted on
   right after the commit, i.e. the new set is whole.
3. **Abort** on any error or signal before the commit: every temporary is deleted (signals
   deferred meanwhile, so cleanup itself cannot be interrupted) and every folder the set
   created is removed again if it is empty.

4. **Superseded files.** A command names the optional files of its family that this run does
   not write (:func:`supersede`: ``run.csv`` and ``run.mat`` of ``run`` without ``--export``,
   the ``live_input_N.csv`` of engagements an earlier session had); the commit removes them
   right after the renames, inside the same deferred-signal block, so a folder never holds an
   earlier run's file beside this run's set. Only those exact names are touched.

Not covered: SIGKILL or a power cut *during* the commit's renames (a few microseconds).
Outside a result set (library use, tests) each
writer still replaces its one file atomically. Output files get mode 0644 whatever the umask.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

FILE_MODE = 0o644

# errno -> what it means for the user (the one-line error names the file with it)
OS_REASONS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENAMETOOLONG: "file name too long",
    errno.EEXIST: "already exists",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "is a folder, not a file",
    errno.EROFS: "read-only file system",
    errno.ENOENT: "no such file or folder",
    errno.ELOOP: "too many levels of symbolic links",
    errno.EIO: "input/output error",
    errno.EFBIG: "file too large",
    errno.EMFILE: "too many open files",
    errno.ENXIO: "no such device",
}


def os_reason(e: OSError) -> str:
    """What an OSError means, in a few words (ENOSPC: 'no space left on the device')."""
    return OS_REASONS.get(e.errno) or (e.strerror or type(e).__name__).lower()


# --- signals ----------------------------------------------------------------------------------
class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that the same cleanup runs."""


_defer = {"depth": 0, "pending": None, "received": None}


def _on_signal(signum, frame):  # runs in the main thread, between bytecodes
    _defer["received"] = signum
    if _defer["depth"] > 0:
        _defer["pending"] = signum
        return
    raise interrupt_for(signum)


def received_signal(reset: bool = False) -> int | None:
    """The last SIGINT/SIGTERM that :func:`_on_signal` saw (an exception it raised inside an
    import can reach the caller as ImportError or worse), None if none; ``reset`` clears it."""
    s = _defer["received"]
    if reset:
        _defer["received"] = None
    return s


def interrupt_for(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def install_signal_handlers() -> dict:
    """Route SIGINT and SIGTERM to :func:`_on_signal` (main thread only; a signal the process
    inherited as ignored, e.g. SIGINT of a background job, stays ignored); return the
    previous handlers for :func:`restore_signal_handlers`."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    prev = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        h = signal.getsignal(s)
        if h is signal.SIG_IGN:
            continue
        prev[s] = h
        signal.signal(s, _on_signal)
    return prev


def restore_signal_handlers(prev: dict) -> None:
    for s, h in prev.items():
        signal.signal(s, h if h is not None else signal.SIG_DFL)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """A block that SIGINT/SIGTERM cannot interrupt: a signal arriving inside is raised (as
    KeyboardInterrupt / :class:`Terminated`) when the outermost such block ends.

    Python runs signal handlers in the main thread whichever thread the kernel delivered the
    signal to, so a flag checked by the handler works where a thread's signal mask would not
    (MuJoCo, numba and Rerun run threads of their own)."""
    prev = {}
    if _defer["depth"] == 0 and signal.getsignal(signal.SIGINT) is not _on_signal:
        prev = install_signal_handlers()
    _defer["depth"] += 1
    try:
        yield
    finally:
        _defer["depth"] -= 1
        if _defer["depth"] == 0:
            restore_signal_handlers(prev)
            pending, _defer["pending"] = _defer["pending"], None
            if pending is not None:
                raise interrupt_for(pending)


# --- result sets ------------------------------------------------------------------------------
class ResultSet:
    """The files of one command run, staged under temporary names and committed together
    (module docstring)."""

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []  # (temporary, final)
        self._made_dirs: list[Path] = []
        self._after: list[Callable[[], None]] = []
        self._superseded: list[Path] = []

    @property
    def files(self) -> list[Path]:
        """Final paths of the staged files, in the order they were staged."""
        return [final for _, final in self._staged]

    def _mkdirs(self, folder: Path) -> None:
        missing = []
        p = folder
        while not p.exists():
            missing.append(p)
            if p.parent == p:
                break
            p = p.parent
        for d in reversed(missing):
            d.mkdir(exist_ok=True)
            self._made_dirs.append(d)

    def temp_for(self, path: str | Path) -> Path:
        """A new, empty temporary file (mode 0644) that :meth:`commit` moves to ``path``.
        The same path staged twice: the later content wins."""
        path = Path(path)
        with signals_deferred():
            self._mkdirs(path.parent)
            tmp = _mktemp(path)
            for t, f in self._staged:
                if f == path:
                    t.unlink(missing_ok=True)
            self._staged = [(t, f) for t, f in self._staged if f != path] + [(tmp, path)]
        return tmp

    def discard(self, tmp: Path) -> None:
        """Delete one staged temporary (its writer failed) and forget it."""
        with signals_deferred():
            tmp.unlink(missing_ok=True)
            self._staged = [(t, f) for t, f in self._staged if t != tmp]

    def supersede(self, *paths: str | Path) -> None:
        """Files of this command's family that the commit removes unless this run staged
        them (module docstring, 4)."""
        self._superseded.extend(Path(p) for p in paths)

    def after_commit(self, fn: Callable[[], None]) -> None:
        """Call ``fn`` once the set is in place (e.g. open a viewer on it)."""
        self._after.append(fn)

    def commit(self) -> list[Path]:
        """Move every staged file into place; return their final paths. On an error before
        the renames nothing has moved (the caller aborts)."""
        for tmp, final in self._staged:  # content on disk before any name changes
            if final.is_dir():
                raise IsADirectoryError(errno.EISDIR, "is a folder, cannot replace it",
                                        str(final))
            _fsync_file(tmp)
        with signals_deferred():
            done = []
            for tmp, final in self._staged:
                os.replace(tmp, final)
                done.append(final)
            # by the file each name reaches, not by spelling: d/../d/run.csv is d/run.csv
            written = {os.path.realpath(f) for f in done}
            gone = [p for p in self._superseded if os.path.realpath(p) not in written
                    and (p.is_file() or p.is_symlink())]
            for p in gone:
                p.unlink(missing_ok=True)
            for d in {f.parent for f in [*done, *gone]}:
                _fsync_dir(d)
            self._staged = []
            self._made_dirs = []
            self._superseded = []
        for fn in self._after:
            fn()
        self._after = []
        return done

    def abort(self) -> None:
        """Delete every temporary and the folders this set created (if left empty)."""
        with signals_deferred():
            for tmp, _ in self._staged:
                tmp.unlink(missing_ok=True)
            self._staged = []
            for d in reversed(self._made_dirs):
                with contextlib.suppress(OSError):
                    d.rmdir()
            self._made_dirs = []
            self._after = []
            self._superseded = []


_active: list[ResultSet] = []


def active_result_set() -> ResultSet | None:
    """The result set the current command writes into, or None (each file on its own)."""
    return _active[-1] if _active else None


def supersede(*paths: str | Path) -> None:
    """Name files of the running command's family that this run does not write: the active
    result set removes them when it commits (module docstring, 4). Outside a result set
    (library use) nothing is removed."""
    rs = active_result_set()
    if rs is not None:
        rs.supersede(*paths)


@contextlib.contextmanager
def result_set() -> Iterator[ResultSet]:
    """Stage every file written inside the block; commit them together when it ends
    normally, delete them all when it raises (signals included)."""
    rs = ResultSet()
    _active.append(rs)
    try:
        yield rs
        rs.commit()
    except BaseException:
        rs.abort()
        raise
    finally:
        _active.remove(rs)


@contextlib.contextmanager
def staging(rs: ResultSet) -> Iterator[ResultSet]:
    """Make ``rs`` the active result set inside the block, without committing or aborting
    it (the caller decides, e.g. the CLI commits on exit codes 0 and 1)."""
    _active.append(rs)
    try:
        yield rs
    finally:
        _active.remove(rs)


def _mktemp(path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                               dir=path.parent)
    os.close(fd)
    # mkstemp makes the file 0600; an output is an ordinary file, readable by others (not
    # via os.umask: reading it means setting it, which races with other threads)
    os.chmod(tmp, FILE_MODE)
    return Path(tmp)


def _fsync_file(p: Path) -> None:
    fd = os.open(p, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(d: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system syncs folders
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def staged_file(path: str | Path) -> Iterator[Path]:
    """A temporary file that becomes ``path``: in the active result set (moved at its commit)
    or, without one, moved into place when the block ends. On an exception it is deleted; an
    OSError that names no file (a write on a full disk) is given ``path``'s name."""
    path = Path(path)
    with _named(path):
        with _staged(path) as tmp:
            yield tmp


@contextlib.contextmanager
def _named(path: Path) -> Iterator[None]:
    try:
        yield
    except OSError as e:
        if e.filename is not None or e.errno is None:
            raise
        raise type(e)(e.errno, e.strerror, str(path)) from None


@contextlib.contextmanager
def _staged(path: Path) -> Iterator[Path]:
    rs = active_result_set()
    if rs is not None:
        tmp = rs.temp_for(path)
        try:
            yield tmp
        except BaseException:
            rs.discard(tmp)
            raise
        return
    with signals_deferred():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _mktemp(path)
    try:
        yield tmp
        _fsync_file(tmp)
        with signals_deferred():
            os.replace(tmp, path)
    except BaseException:
        with signals_deferred():
            tmp.unlink(missing_ok=True)
        raise


# --- writers ----------------------------------------------------------------------------------
def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` as part of the active result set (module docstring)."""
    with staged_file(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return _plain(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None  # JSON has no NaN/inf; a non-finite number is reported as null
    if isinstance(obj, Path):
        return str(obj)
    return obj


def json_text(obj) -> str:
    """JSON text; a top-level object written during a command gets its ``provenance`` key
    (``bench.records.provenance``)."""
    from bench.records.provenance import stamped

    return json.dumps(_plain(stamped(obj)), indent=2, sort_keys=False) + "\n"


def write_json(path: str | Path, obj) -> Path:
    path = Path(path)
    atomic_write_text(path, json_text(obj))
    return path


def atomic_write_bytes_from(path: str | Path, writer) -> Path:
    """Call ``writer(tmp_path)`` to produce a file, then stage it as ``path``."""
    path = Path(path)
    with staged_file(path) as tmp:
        writer(Path(tmp))
        os.chmod(tmp, FILE_MODE)  # the writer may have made the file anew (0600 or umask)
    return path


def axis_columns(cols: dict, name: str, arr, axes, unit: str) -> dict:
    """Add the columns ``name_<axis> [unit]`` of an (N, k) array to ``cols`` (CSV export)."""
    for i, a in enumerate(axes):
        cols[f"{name}_{a} [{unit}]"] = arr[:, i]
    return cols


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Write a matplotlib figure as PNG atomically and close it, whatever happens."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write_bytes_from(path, lambda tmp: fig.savefig(tmp, format="png",
                                                                     dpi=dpi))
    finally:
        plt.close(fig)

"""SIGINT, SIGTERM, SIGHUP and SIGQUIT as exceptions at points where they do no harm, and worker processes that
end with their parent. The command line installs the handlers (:func:`install`); the library works without them.

- In the command's own process SIGINT raises KeyboardInterrupt and SIGTERM, SIGHUP (the terminal closed) and
  SIGQUIT raise :class:`Terminated` (:data:`TERMINATING`), so
  that every ``finally`` and ``with`` runs: temporary files are removed, worker pools are terminated, a
  result folder is left as it was.
- While Exudyn's solver runs (:func:`deferred`), the exception waits until the solver returns: raised inside
  a Python user function, Exudyn would report it as a solver failure instead. Inside a finalizer, where an
  exception would be dropped, the signal is delivered again 50 ms later.
- Only the first interrupt counts: later signals neither interrupt the cleanup nor the deferral, and a
  cleanup that has not ended after :data:`GRACE_S` is ended with the same exit status.
- Worker processes (forked from the command) ignore SIGINT, which the terminal sends to the whole process
  group, and die silently on the :data:`TERMINATING` signals; the parent ends them. :func:`worker_init`
  also asks Linux to send them SIGTERM when the parent dies, so that no worker outlives a killed command
  holding its caller's pipes.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from types import FrameType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import threading

# threading, multiprocessing and ctypes are imported where they are used: the stepper imports this module,
# also inside an FMU, whose embedded interpreter should not import threading at start-up


TERMINATING: tuple[int, ...] = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, name)
)
"""The signals that end a command as SIGTERM does (exit status 128 + the signal's number)."""


class Terminated(BaseException):
    """SIGTERM (or another of :data:`TERMINATING`, ``signum``) arrived (a BaseException, like KeyboardInterrupt:
    ``except Exception`` does not swallow it)."""

    def __init__(self, message: str = "terminated (SIGTERM)", signum: int = signal.SIGTERM):
        super().__init__(message)
        self.signum = signum


_main_pid: int | None = None
_deferred = 0
_pending: int | None = None


GRACE_S = 10.0
"""Seconds an interrupted command has for its cleanup before it is ended anyway (multiprocessing's
Pool.terminate can hang for ever when a worker died holding a queue lock, e.g. after SIGTERM to the group)."""

_watchdog: threading.Timer | None = None
_first: int | None = None
"""The signal of the first interrupt, once there was one."""


def end_children() -> None:
    """Kill (SIGKILL) every process this one started with multiprocessing that is still alive: pool workers,
    including any the pool started after the old ones died and which never reached their initializer (a
    fork can hang in a lock another thread held). Called when an interrupted command ends, so that no
    worker outlives it holding its caller's pipes."""
    if "multiprocessing" not in sys.modules:
        return
    import multiprocessing

    with contextlib.suppress(Exception):
        for child in multiprocessing.active_children():
            with contextlib.suppress(Exception):
                child.kill()


def _force_exit(signum: int) -> None:
    word, code = ("interrupted", 130) if signum == signal.SIGINT else ("terminated", 128 + signum)
    end_children()
    with contextlib.suppress(Exception):
        sys.stderr.write(f"exufinger: {word} (cleanup did not end within {GRACE_S:g} s)\n")
        sys.stderr.flush()
    os._exit(code)


def _arm_watchdog(signum: int) -> None:
    import threading

    global _watchdog, _first
    if _watchdog is None:
        _first = signum
        _watchdog = threading.Timer(GRACE_S, _force_exit, args=(signum,))
        _watchdog.daemon = True
        _watchdog.start()


def received() -> int | None:
    """The signal that interrupted this command (SIGINT or one of :data:`TERMINATING`), or None."""
    return _pending if _pending is not None else _first


def _exception(signum: int) -> BaseException:
    """What an interrupt raises: KeyboardInterrupt for SIGINT, :class:`Terminated` for the others."""
    if signum == signal.SIGINT:
        return KeyboardInterrupt()
    return Terminated(f"terminated ({signal.Signals(signum).name})", signum)


def raise_if_interrupted() -> None:
    """After an interrupt, raise it (KeyboardInterrupt or :class:`Terminated`): for an error that third-party
    code made out of the interrupt (matplotlib's writers, fmpy's FMU calls)."""
    signum = received()
    if signum is not None:
        raise _exception(signum)


def _raise_for(signum: int) -> None:
    _arm_watchdog(signum)
    raise _exception(signum)


def _handler(signum: int, frame: FrameType | None) -> None:
    global _pending
    if os.getpid() != _main_pid:  # a worker forked from the command: its parent ends it
        if signum in TERMINATING:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
        return
    if _watchdog is not None:  # already interrupted: the cleanup runs, and the watchdog ends it if it hangs
        return
    if _deferred:  # recorded (a terminating signal first); the watchdog ends a deferral that never returns
        _pending = signum if signum in TERMINATING or _pending is None else _pending
        _arm_watchdog(_pending)
        return
    if _in_finalizer(frame):
        # inside a finalizer or weakref callback an exception is printed and dropped: deliver it again shortly
        import threading

        threading.Timer(0.05, os.kill, args=(os.getpid(), signum)).start()
        return
    _raise_for(signum)


def _in_finalizer(frame: FrameType | None, depth: int = 8) -> bool:
    """True if ``frame`` runs inside a ``__del__`` or a weakref callback (within ``depth`` frames)."""
    while frame is not None and depth > 0:
        if frame.f_code.co_name == "__del__" or frame.f_code.co_filename.endswith("weakref.py"):
            return True
        frame, depth = frame.f_back, depth - 1
    return False


def install() -> None:
    """Handle SIGINT and the :data:`TERMINATING` signals as described in the module docstring, in this process
    and its forks."""
    global _main_pid, _fork_hooks, _installed
    _main_pid = os.getpid()
    for signum in (signal.SIGINT, *TERMINATING):
        signal.signal(signum, _handler)
    _installed = True
    if not _fork_hooks and hasattr(os, "register_at_fork"):
        os.register_at_fork(before=_before_fork, after_in_child=_after_fork_in_child)
        _fork_hooks = True


def uninstall() -> None:
    """End what :func:`install` does to later forks (the caller restores the signal handlers it replaced)."""
    global _installed
    _installed = False


_installed = False
_fork_hooks = False
_forked_by: int | None = None
"""The process that forked last (the child sees its parent's pid here)."""
_prctl: Any = None
"""libc's prctl, looked up in the parent before a fork (the child must not load anything: a fork from one
of several threads can inherit a lock another thread held)."""


def _before_fork() -> None:
    global _prctl, _forked_by
    _forked_by = os.getpid()
    if _installed and _prctl is None and sys.platform.startswith("linux") and _forked_by == _main_pid:
        import ctypes

        with contextlib.suppress(AttributeError, OSError):
            _prctl = ctypes.CDLL(None, use_errno=True).prctl


def _after_fork_in_child() -> None:
    """In every process forked from the command (while :func:`install`'s handlers are in place), before any
    other code: die with the parent, and end at once if the command was already interrupted. A pool
    replaces the workers a signal to the process group killed; such a fork can hang in an inherited lock
    before :func:`worker_init` runs, and would outlive the command holding its caller's pipes."""
    if not _installed or _forked_by != _main_pid:  # the handlers were removed, or a fork of a fork
        return
    if _first is not None or _pending is not None:
        os._exit(1)
    if _prctl is not None:
        _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != _main_pid:  # the command died before the request took effect
        os._exit(1)


class _Deferral:
    """The context manager of :func:`deferred` (a class, not a generator: the stepper enters one per chunk)."""

    __slots__ = ()

    def __enter__(self) -> None:
        global _deferred
        _deferred += 1

    def __exit__(self, *exc: object) -> None:
        global _deferred, _pending
        _deferred -= 1
        if not _deferred and _pending is not None:
            signum, _pending = _pending, None
            _raise_for(signum)


_DEFERRAL = _Deferral()


def deferred() -> _Deferral:
    """Inside, an interrupt is only recorded; it is raised on leaving (replacing any other exception)."""
    return _DEFERRAL


PR_SET_PDEATHSIG = 1


def worker_init() -> None:
    """In a worker process: ignore SIGINT, die on the :data:`TERMINATING` signals, and get SIGTERM when the
    parent dies (Linux)."""
    import ctypes
    import multiprocessing

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for signum in TERMINATING:
        signal.signal(signum, signal.SIG_DFL)
    parent = multiprocessing.parent_process()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(AttributeError, OSError, TypeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    forked = multiprocessing.get_start_method(allow_none=True) in (None, "fork")
    if forked and parent is not None and os.getppid() != parent.pid:  # the parent died before the request
        os._exit(1)


_worker_ready = False


def in_worker() -> None:
    """Call at the start of a task that may run in a pool this package does not create (exudyn's
    ParameterVariation): :func:`worker_init` once per pool worker process; nothing in any other process."""
    import multiprocessing

    global _worker_ready
    me = multiprocessing.current_process()
    if not _worker_ready and me.daemon and "PoolWorker" in me.name:  # a multiprocessing.Pool worker
        worker_init()
        _worker_ready = True

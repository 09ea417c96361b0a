"""The command line, ``exufinger SUBCOMMAND``: a shell over the library that the library never imports.

:mod:`.app` builds the parser and maps errors onto exit codes; :mod:`.common` holds what every
subcommand shares; :mod:`.studies`, :mod:`.fmu` and :mod:`.pictures` add their subcommands. :func:`main`
installs the interrupt handlers first, so that SIGINT, SIGTERM, SIGHUP or SIGQUIT even while the modules load
ends in one line (exit 130, or 128 + the signal's number: 143, 129, 131), never a traceback.
"""

from __future__ import annotations

import os
import sys

EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


def report_interrupt(exc: BaseException) -> int:
    """The one line and the exit status of an interrupt: 130 for SIGINT (KeyboardInterrupt), 128 + the signal's
    number for the others (143 for SIGTERM)."""
    from exufinger.simulation.interrupts import Terminated

    if isinstance(exc, Terminated):
        print("exufinger: terminated", file=sys.stderr)
        return 128 + exc.signum
    print("exufinger: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


def main(argv: list[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); returns the exit status. The
    interrupt handlers it installs are removed again when it returns."""
    import signal

    from exufinger.simulation import interrupts

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, *interrupts.TERMINATING)}
    interrupts.install()
    for stream in (sys.stdout, sys.stderr):  # arguments with undecodable bytes are echoed, not a crash
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            reconfigure(errors="backslashreplace")
    try:
        try:
            # an interrupt while Exudyn's extension initialises waits until the import is done: raised
            # inside it, Exudyn reports a failed import, and Python would end the process with SIGINT
            with interrupts.deferred():
                from exufinger.cli.app import main as run
        except (KeyboardInterrupt, interrupts.Terminated) as exc:
            return report_interrupt(exc)
        return run(argv)
    finally:
        interrupts.uninstall()
        for s, handler in previous.items():
            signal.signal(s, handler)


def console() -> int:
    """The ``exufinger`` program: :func:`main`, then the interrupt signals ignored while the interpreter exits
    (the work is done; a signal then would only turn the exit status into a kill)."""
    import signal

    from exufinger.simulation.interrupts import TERMINATING, end_children

    code = main()
    for signum in (signal.SIGINT, *TERMINATING):
        signal.signal(signum, signal.SIG_IGN)
    if code == EXIT_INTERRUPTED or code in (128 + s for s in TERMINATING):
        end_children()  # a worker the pool started as the old ones died, and that never got going
        # everything is cleaned up; end now: an interrupt that passed through Python code run by an
        # extension (pybind11's exec) makes the interpreter re-raise SIGINT at exit despite the handling
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


__all__ = ["main", "console"]

"""The ``solo-sim`` console script.

The stop handler (``interrupts.handling``) is installed before the command line is imported: a
Ctrl-C while Python imports it, or while a C extension initialises (which turns the interrupt
into "ImportError: initialization failed"), then ends in one line too, not a traceback.
"""

import gc
import signal

from . import interrupts


def main() -> int:
    try:
        with interrupts.handling():
            try:
                from .cli import main as cli_main

                return cli_main()
            except BaseException as exc:
                if not interrupts.caused(exc):
                    raise
                return interrupts.report()
    finally:
        # The command has ended, its outputs closed: a Ctrl-C from now on ends the process at
        # once, with no traceback (Python's own handler would raise in the interpreter's exit).
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        # At exit Python's collector walks every object left, numba's compiler's by the hundred
        # thousand: 1 to 1.5 s on a busy 2-core machine, most of a stop's time to exit. Frozen,
        # it skips them (0.1 to 0.35 s), and the operating system frees them.
        gc.freeze()

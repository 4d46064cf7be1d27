"""The ``solo-sim`` console script.

The stop handler (``interrupts.handling``) is installed before the command line is imported: a
Ctrl-C while Python imports it, or while a C extension initialises (which turns the interrupt
into "ImportError: initialization failed"), then ends in one line too, not a traceback.
"""

from . import interrupts


def main() -> int:
    with interrupts.handling():
        try:
            from .cli import main as cli_main

            return cli_main()
        except BaseException as exc:
            if not interrupts.caused(exc):
                raise
            return interrupts.report()

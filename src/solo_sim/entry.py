"""The ``solo-sim`` console script.

``cli.main`` handles Ctrl-C and SIGTERM once it runs; this wrapper covers the moment before, while
Python imports the command line, so a Ctrl-C at start-up ends in one line too, not a traceback.
"""

import sys


def main() -> int:
    try:
        from .cli import main as cli_main

        return cli_main()
    except KeyboardInterrupt:
        print("solo-sim: interrupted (SIGINT)", file=sys.stderr)
        return 130

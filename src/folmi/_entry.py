"""The ``folmi`` console script: an interrupt during start-up is one line, exit 130.

The script imports this small module first; it installs a SIGINT handler before the
command line (argparse, the subcommands) is imported, which :func:`folmi.cli.main` then
replaces with its own.
"""

import os
import signal
import sys


def _interrupted(signum, frame) -> None:  # until main() takes over: exit at once, no traceback
    os.write(2, b"folmi: interrupted\n")
    os._exit(130)


def install() -> None:
    """The start-up handler (an ignored SIGINT stays ignored)."""
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, _interrupted)


def main() -> int:
    install()
    from .cli import main as cli_main  # after the handler: the import may be interrupted

    return cli_main()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

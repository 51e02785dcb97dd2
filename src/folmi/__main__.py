"""``python -m folmi``: the command line; an interrupt at any point is one line, exit 130."""

import os
import signal
import sys


def _interrupted(signum, frame) -> None:  # until main() takes over: exit at once, no traceback
    os.write(2, b"folmi: interrupted\n")
    os._exit(130)


if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
    signal.signal(signal.SIGINT, _interrupted)

from .cli import main  # noqa: E402  (after the handler: the import may be interrupted)

sys.exit(main())

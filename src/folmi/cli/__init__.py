"""The ``folmi`` command line: argument parsing and printing only.

Every failure is one line on stderr, never a traceback: bad input, a bad option or an
output that cannot be written exit 2 (checked before computing where possible); an
interrupt (Ctrl-C) exits 130, SIGTERM 143 (temporary files removed); a bug exits 70
(``FOLMI_DEBUG=1`` shows its traceback).
Importing this module is cheap: the subcommands (numpy, the solvers) load inside
:func:`main`, where an interrupt is caught.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
import warnings

from ..errors import InputError, printable

# one module per subcommand, each with register(subparsers) and run(args) -> exit code
COMMANDS = ["analyze", "check_certificate", "design", "margin", "plot", "realize", "reproduce",
            "simulate", "sweep", "verify"]


class OptionValueError(argparse.ArgumentTypeError):
    """Raised by a ``type=`` function for a well-formed value out of range: :func:`main`
    returns 2 with one line (as for any bad value), where a malformed command line is
    argparse's SystemExit(2)."""


class _BadOptionValue(Exception):
    def __init__(self, prog: str, option: str, problem: str):
        super().__init__(f"{prog}: {printable(option)}: {printable(problem)}")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line on stderr, exit 2
        exc = sys.exc_info()[1]  # argparse's ArgumentError, raised while the type= one was
        if isinstance(exc, argparse.ArgumentError) and \
                isinstance(exc.__context__, OptionValueError):
            raise _BadOptionValue(self.prog, exc.argument_name or "", str(exc.__context__))
        self.exit(2, f"{self.prog}: error: {printable(message)}\n")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(
        prog="folmi",
        description="Design and certify robust controllers for fractional-order interval systems.",
    )
    parser.add_argument("--version", action="version", version=f"folmi {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _say(command: str, message: str) -> None:
    print(f"folmi{command}: {printable(message)}", file=sys.stderr, flush=True)


class _Terminated(BaseException):
    """SIGTERM, raised where the command is, so that its clean-ups (temporary files of an
    atomic write) run before the exit."""


def _terminate(signum, frame):
    raise _Terminated


def _raise_interrupts():
    """SIGINT raises KeyboardInterrupt and SIGTERM :class:`_Terminated` (main thread; an
    ignored signal stays ignored); returns the handlers to restore, or None."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = {}
    for sig, handler in ((signal.SIGINT, signal.default_int_handler),
                         (signal.SIGTERM, _terminate)):
        old = signal.getsignal(sig)
        if old in (signal.SIG_IGN, None) or (sig == signal.SIGTERM and old != signal.SIG_DFL):
            continue  # ignored, or a caller's own handler (sweep installs one for SIGTERM)
        previous[sig] = old
        signal.signal(sig, handler)
    return previous or None


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit code (argparse raises SystemExit for --help,
    --version and usage errors, exit 2 with one line)."""
    previous = _raise_interrupts()
    command = ""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f" {args.command}"
        with warnings.catch_warnings():
            # numpy's overflow / invalid-value warnings name folmi's source lines, not the
            # input: the commands check their results and say what went wrong in one line
            warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args))
    except InputError as exc:
        _say(command, str(exc))
        return 2
    except _BadOptionValue as exc:
        print(exc, file=sys.stderr, flush=True)
        return 2
    except BrokenPipeError as exc:
        if exc.filename is not None:  # an output file (a FIFO) whose reader closed it early
            _say(command, f"{exc.filename}: cannot write: {exc.strerror or exc}")
            return 2
        # standard output, e.g. `folmi verify ... | head`: quiet, as a SIGPIPE would be
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # a file problem that the checks before computing did not foresee
        where = f"{exc.filename}: " if exc.filename else ""
        _say(command, f"{where}{exc.strerror or exc}")
        return 2
    except KeyboardInterrupt:
        if previous is not None and signal.SIGINT in previous:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C: no traceback
        _say(command, "interrupted")
        return 130
    except _Terminated:
        _say(command, "terminated (SIGTERM); no output was left half-written")
        return 143
    except MemoryError:
        _say(command, "out of memory: the problem asked for is too large (fewer samples, "
             "vertices, steps or pixels)")
        return 2
    except SystemExit:
        raise
    except BaseException as exc:  # a bug, or a solver's panic (not an Exception): one line
        if os.environ.get("FOLMI_DEBUG"):
            raise
        text = str(exc)
        text = text if len(text) <= 300 else text[:300] + "..."
        _say(command, f"internal error: {type(exc).__name__}: {text} (please report it; "
             "FOLMI_DEBUG=1 shows the traceback)")
        return 70
    finally:
        for sig, handler in (previous or {}).items():
            signal.signal(sig, handler)

"""The command line's first line of defence against Ctrl-C: imported first by the package
(builtin modules only, so it runs within milliseconds of the interpreter's start), it
records SIGINT in the ``visrhc`` command's process until the command's own handler takes
over (:func:`visrhc.interrupts.handling_sigint`, which then ends the command with its one
line). Elsewhere (the Python API) it does nothing."""

import os
import signal
import sys
import threading

#: SIGINTs received before the command's handler.
early = {"count": 0}


def cli_process() -> bool:
    """Is this process the ``visrhc`` command line (the script, or ``python -m visrhc.cli``)?"""
    argv = getattr(sys, "orig_argv", None) or sys.argv
    if "-m" in argv:
        i = argv.index("-m")
        return argv[i + 1 : i + 2] in (["visrhc.cli"], ["visrhc"])
    return bool(sys.argv) and os.path.basename(sys.argv[0]) == "visrhc"


def record(signum, frame):
    early["count"] += 1
    if early["count"] >= 3:  # a third: stop as Python would
        raise KeyboardInterrupt


if (cli_process() and threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
    signal.signal(signal.SIGINT, record)

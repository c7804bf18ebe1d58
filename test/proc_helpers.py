"""Child processes as a terminal would start them."""
import signal


def sigint_default() -> None:
    """A ``preexec_fn``: SIGINT as a terminal's foreground job has it. A test run in the
    background (under nohup, ``&``, a CI runner) inherits it ignored, its children too, and
    a Python child then never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)

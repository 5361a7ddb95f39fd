"""Test-session set-up shared by every test folder."""

import signal


def pytest_configure(config):
    """Make SIGINT raise KeyboardInterrupt in this process and its children, however pytest was started.

    A process started in the background of a non-interactive shell (``cmd &`` in a script, nohup) inherits
    SIGINT as ignored, and Python then installs no KeyboardInterrupt handler; the CLI's Ctrl-C tests (which
    send SIGINT to themselves or to a child `aca-gym`) would then test nothing.  Ignored signals are inherited
    across exec, so restoring the default here also restores it for the subprocesses the tests start.
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)

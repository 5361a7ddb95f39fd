"""Test-session set-up shared by every test folder."""

import os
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
    # The suite is not a user's training script: torch's thread warning (aca_gym/torch_threads.py) would fire
    # at whichever test first resets an env after torch is imported, and break the tests that turn warnings
    # into errors depending on the order.  tests/test_torch_threads.py checks the warning in subprocesses.
    import aca_gym.torch_threads

    aca_gym.torch_threads._looked = True


def pytest_sessionfinish(session, exitstatus):
    """On CI (``CI=true``, where .ci/run installs every extra) a skipped test fails the run: a skip there means
    an extra or a system package is missing, and what it hides would land untested."""
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = len(reporter.stats.get("skipped", [])) if reporter is not None else 0
    if os.environ.get("CI") == "true" and skipped and session.exitstatus == 0:
        if reporter is not None:
            reporter.write_line(f"CI: {skipped} test(s) skipped; every extra is installed here, so that is a failure")
        session.exitstatus = 1

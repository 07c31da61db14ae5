"""Shared pytest configuration: ``--full`` runs the tests marked ``slow``."""
import pytest


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true", default=False,
                     help="also run the heavy tests marked 'slow'")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--full"):
        return
    skip_slow = pytest.mark.skip(reason="heavy case: run with --full")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip_slow)


@pytest.fixture(scope="session", autouse=True)
def python_sigint_handler():
    """Ctrl-C as in an interactive run: Python's KeyboardInterrupt handler for SIGINT.

    A test run started in the background by a shell without job control (``cmd &`` in a
    script, as CI runners may do) inherits SIGINT *ignored*, and Python then installs no
    handler: the interrupt tests, which send SIGINT to this process, would wait forever. The
    handler is installed for the session and the inherited disposition restored after."""
    import signal
    before = signal.getsignal(signal.SIGINT)
    if not callable(before):
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if not callable(before):
        signal.signal(signal.SIGINT, before)

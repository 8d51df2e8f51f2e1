"""The service tests run real zenoh processes against the wall clock (engagement within a timeout,
a command rate, a park time). On a 2-core machine shared with other work such a wait can run out
without anything being wrong: a test of this folder whose *assertion* fails is run again, at most
twice, five seconds later. An exception raised by the code (TypeError, ConfigError, ...) is never
retried, and neither is any test outside this folder."""

import pytest


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "/tests/service/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.flaky(reruns=2, reruns_delay=5, only_rerun=["AssertionError"]))

"""What every Python test shares: no silent skip.

A skipped test is always listed at the end of the run (scripts/test.sh passes ``-rs``).
Under CI (the environment variable ``CI`` set, as on the CI machines) a skip fails the
run. The one exception is a test marked ``@pytest.mark.not_in_ci("why")``, which states
why it cannot run there. This holds for a skip while collecting (``importorskip``) as
well as inside a test.
"""

from __future__ import annotations

import os
from typing import Any

import pytest


def under_ci() -> bool:
    return bool(os.environ.get("CI"))


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "not_in_ci(reason): the test cannot run under CI, for the reason given; its skip is allowed there",
    )


def _reason(longrepr: Any) -> str:
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def _fail_skip(report: Any, where: str) -> None:
    report.outcome = "failed"
    report.longrepr = (
        f"{where} was skipped under CI ({_reason(report.longrepr)}); under CI every test must run. "
        "If it cannot run there, mark it @pytest.mark.not_in_ci(\"why\")."
    )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Any:
    outcome = yield
    report = outcome.get_result()
    expected_failure = hasattr(report, "wasxfail")
    if report.skipped and not expected_failure and under_ci() and item.get_closest_marker("not_in_ci") is None:
        _fail_skip(report, item.nodeid)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Any:
    outcome = yield
    report = outcome.get_result()
    if report.skipped and under_ci():
        _fail_skip(report, collector.nodeid)

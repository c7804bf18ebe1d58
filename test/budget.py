"""The suite's time budget, as a pytest plugin (loaded by conftest.py).

A test that takes longer than :data:`SLOW_S` s (setup, call and teardown together) at the
machine's own pace must say why: ``@pytest.mark.slow("one line: what takes the time")``.
One that does not fails with that request, so the suite's length cannot creep up unseen; a
``slow`` marker without its one-line reason is a collection error. The pace is the
machine's load per CPU (:func:`pace`): beside other work a test's wall time grows by it,
and a verdict that depended on what else the machine ran would be a flake. ``make test``
prints the slowest 15 tests (``--durations=15``); docs/testing.md has the table and how to
regenerate it.
"""
from __future__ import annotations

import os
from collections.abc import Iterable

import pytest

#: s a test may take without a ``slow`` marker (setup + call + teardown)
SLOW_S = 20.0


def marker_problem(args: tuple, kwargs: dict) -> str | None:
    """What is wrong with a ``slow`` marker's arguments (None: one line of reason)."""
    reasons = list(args) + list(kwargs.values())
    if len(reasons) != 1 or set(kwargs) - {"reason"} or not isinstance(reasons[0], str) \
            or not reasons[0].strip() or "\n" in reasons[0]:
        return ("a slow marker takes one argument, a one-line reason: "
                "@pytest.mark.slow(\"a 60 s real-time session\")")
    return None


def pace() -> float:
    """How many times slower than alone a test runs now: the 1-min load average per CPU
    this process may use, at least 1 (a CPU-bound test gets CPUs/load of one)."""
    return max(1.0, os.getloadavg()[0] / len(os.sched_getaffinity(0)))


def over_budget(durations: Iterable[float], slow: bool, limit_s: float = SLOW_S,
                slowdown: float = 1.0) -> str | None:
    """The budget's verdict on one test: its phases' durations (s), whether it carries a
    ``slow`` marker, and the machine's :func:`pace` while it ran; a message if it broke the
    rule, else None."""
    total = sum(durations)
    if total / slowdown > limit_s and not slow:
        at = f" ({total / slowdown:.1f} s at a load of {slowdown:.2g} per CPU)" \
            if slowdown > 1 else ""
        return (f"took {total:.1f} s{at}, over the {limit_s:g} s budget without a slow marker: "
                f"make it faster, or mark it @pytest.mark.slow(\"<why>\")")
    return None


def check_slow_markers(items) -> None:
    """A collection error for a ``slow`` marker without its one-line reason."""
    for item in items:
        for mark in item.iter_markers("slow"):
            problem = marker_problem(mark.args, mark.kwargs)
            if problem:
                raise pytest.UsageError(f"{item.nodeid}: {problem}")


#: per running test, after each phase: (its duration in s, the machine's pace then)
_phases: dict[str, list[tuple[float, float]]] = {}


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    _phases.setdefault(item.nodeid, []).append((call.duration, pace()))
    if report.when != "teardown":
        return
    durations, paces = zip(*_phases.pop(item.nodeid))
    problem = over_budget(durations, item.get_closest_marker("slow") is not None,
                          slowdown=max(paces))  # the most of the phases' paces
    if problem and report.passed:
        report.outcome = "failed"
        report.longrepr = f"{item.nodeid}: {problem}"

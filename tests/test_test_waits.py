"""No test sleeps to synchronize or times itself (issue 31): a ``sleep(x)`` and then an assertion passes only when x
was long enough, which load decides, and a wall-clock bound on speed fails on a busy machine. Tests wait on events
(a ready line, a file, a condition, ``Popen.wait(timeout=...)``) through tests/support/waiting.py, the one module
here that may call ``sleep`` or read a clock; speed is measured in benchmarks/. This file parses tests/**/*.py and
names every call elsewhere of ``sleep`` or of ``time.time``/``monotonic``/``perf_counter`` (and their ``_ns``)."""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
ALLOWED = {TESTS / "support" / "waiting.py"}
CLOCKS = {"time", "time_ns", "monotonic", "monotonic_ns", "perf_counter", "perf_counter_ns", "sleep"}


def clock_calls(source: str, filename: str = "<string>") -> list[str]:
    """``file:line: name()`` for every call of ``time.<clock>`` / ``time.sleep`` / ``asyncio.sleep``, or of a bare
    name imported from ``time``."""
    tree = ast.parse(source, filename)
    imported = {alias.asname or alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                and node.module == "time" for alias in node.names if alias.name in CLOCKS}
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        if (isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name)
                and ((func.value.id == "time" and func.attr in CLOCKS) or func.attr == "sleep")):
            found.append((node.lineno, f"{func.value.id}.{func.attr}()"))
        elif isinstance(func, ast.Name) and func.id in imported:
            found.append((node.lineno, f"{func.id}()"))
    return [f"{filename}:{line}: {name}" for line, name in sorted(found)]


def test_no_test_sleeps_or_reads_the_clock():
    problems = []
    for path in sorted(TESTS.rglob("*.py")):
        if path not in ALLOWED:
            problems += clock_calls(path.read_text(), str(path.relative_to(TESTS.parent)))
    assert not problems, ("tests that sleep or read the clock (wait on an event with tests/support/waiting.py; "
                          "measure speed in benchmarks/):\n" + "\n".join(problems))


def test_the_check_names_each_sleep_and_clock_read():
    bad = ("import time, asyncio\nfrom time import sleep as nap, perf_counter\ntime.sleep(0.5)\nnap(1)\n"
           "t = time.monotonic()\nperf_counter()\nasyncio.sleep(1)\ntime.time_ns()\n")
    assert clock_calls(bad, "bad.py") == ["bad.py:3: time.sleep()", "bad.py:4: nap()", "bad.py:5: time.monotonic()",
                                          "bad.py:6: perf_counter()", "bad.py:7: asyncio.sleep()",
                                          "bad.py:8: time.time_ns()"]
    assert clock_calls("import time\ntime.strftime('%Y')\nx.wait(timeout=3)\n") == []

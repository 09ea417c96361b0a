"""The adversarial catalogue: every input, call sequence, signal and file-system fault that once gave a
traceback, a crash, a half-written result or silent nonsense, each kept as a test. A crash of the host is a
failing test, not a dead test run: FMU call sequences and signals run in processes of their own.

At the end of a run the catalogue reports how many of its cases held (the hooks are in tests/conftest.py)."""

import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))  # helpers, hosts, fmi_slave

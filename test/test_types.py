"""The static type check as a test: mypy on the core and the nodes, configured by mypy.ini."""

import importlib.util
from pathlib import Path
import subprocess
import sys

import pytest

WORKSPACE = Path(__file__).resolve().parents[1]


def test_mypy_finds_nothing():
    if importlib.util.find_spec('mypy') is None:
        pytest.skip(f'mypy is not importable from {sys.executable} (tools/requirements.txt)')
    result = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', str(WORKSPACE / 'mypy.ini')],
        cwd=WORKSPACE, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Success: no issues found' in result.stdout, result.stdout + result.stderr

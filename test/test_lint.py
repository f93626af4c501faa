"""Linters run as tests: ruff (pycodestyle, pyflakes, pep257 docstrings, imports), line 99."""

from pathlib import Path
import shutil
import subprocess

WORKSPACE = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = shutil.which('ruff')
    assert ruff, 'ruff is not installed (tools/requirements.txt)'
    result = subprocess.run(
        [ruff, 'check', '--no-cache', '--config', str(WORKSPACE / 'ruff.toml'),
         'src', 'test', 'tools', 'bench', 'docker'],
        cwd=WORKSPACE, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr

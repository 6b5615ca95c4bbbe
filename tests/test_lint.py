"""Lint as a test, as a ROS 2 package's test_flake8 does: ruff with the one configuration of
pyproject.toml (pycodestyle, pyflakes, import order, one quote style) over every Python file."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_code_passes_ruff():
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "."], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr

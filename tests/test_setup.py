"""tools/setup.sh: a set-up checkout is left alone, and a failing step is named."""
import os
import subprocess
from pathlib import Path

SETUP = Path(__file__).resolve().parents[1] / "tools" / "setup.sh"


def setup(**env):
    return subprocess.run(["bash", str(SETUP)], capture_output=True, text=True, timeout=600,
                          env={**os.environ, **env})


def test_second_setup_reuses_everything():
    result = setup()
    assert result.returncode == 0, result.stderr
    assert "evogym: using cached wheel" in result.stdout
    assert "installing" not in result.stdout and "compiled" not in result.stdout


def test_a_failing_step_is_named_with_its_fix():
    result = setup(PYTHON="/nonexistent/python3")
    assert result.returncode == 1
    assert 'FAILED at step "python"' in result.stderr and "To fix: install Python 3.11" in result.stderr

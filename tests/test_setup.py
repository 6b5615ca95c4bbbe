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
    for build in ("patched", "upstream"):
        assert f"evogym ({build}): using cached wheel" in result.stdout
    assert "installing" not in result.stdout and "compiled" not in result.stdout


def test_a_failing_step_is_named_with_its_fix():
    result = setup(PYTHON="/nonexistent/python3")
    assert result.returncode == 1
    assert 'FAILED at step "python"' in result.stderr and "To fix: install Python 3.11" in result.stderr


def installed_evogym() -> str:
    venv_python = SETUP.parents[1] / ".venv" / "bin" / "python"
    return subprocess.run([str(venv_python), "-c", "import importlib.metadata as m; print(m.version('evogym'))"],
                          capture_output=True, text=True, check=True).stdout.strip()


def test_vsr_evogym_picks_the_build():
    try:
        result = setup(VSR_EVOGYM="upstream")
        assert result.returncode == 0, result.stderr
        assert installed_evogym() == "2.0.0"
        assert "compiled" not in result.stdout
    finally:
        result = setup()
    assert result.returncode == 0, result.stderr
    assert installed_evogym().startswith("2.0.0+fixedpoints.")


def test_an_unknown_build_is_named():
    result = setup(VSR_EVOGYM="fast")
    assert result.returncode == 1
    assert "VSR_EVOGYM to one of: patched upstream (it is 'fast')" in result.stderr

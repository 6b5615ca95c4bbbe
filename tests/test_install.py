"""The install layout: what `ros2 run`, ament_index and Python see in the venv prefix."""
import ast
import importlib
import importlib.metadata
import os
import subprocess
import sys

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

PACKAGES = ("vsr_msgs", "vsr_sim", "vsr_learner", "vsr_evolution")


def declared_executables():
    """(package, ROS executable, console script) for every console script a package declares."""
    for package in PACKAGES:
        for entry in importlib.metadata.distribution(package).entry_points.select(group="console_scripts"):
            assert entry.name.startswith("vsr-"), entry.name
            yield package, entry.name.removeprefix("vsr-"), entry.name


def test_every_package_declares_executables():
    assert {package for package, _, _ in declared_executables()} == set(PACKAGES)


@pytest.mark.parametrize("module", ["rclpy", "evogym", "vsr_msgs.msg", "vsr_msgs.srv", "vsr_msgs_py",
                                    "vsr_sim", "vsr_learner", "vsr_evolution"])
def test_import(module):
    importlib.import_module(module)


@pytest.mark.parametrize("package", PACKAGES)
def test_ament_index_has_package(package):
    share = get_package_share_directory(package)
    with open(os.path.join(share, "package.xml")) as f:
        assert f"<name>{package}</name>" in f.read()


def test_ament_prefix_path_defaults_to_the_venv():
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    out = subprocess.run([sys.executable, "-c", "import os; print(os.environ['AMENT_PREFIX_PATH'])"],
                         env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert os.path.samefile(out, sys.prefix)


@pytest.mark.parametrize("package,exe,script", list(declared_executables()))
def test_ros2_run_finds_and_runs_executable(package, exe, script):
    # ros2run: <prefix of the package>/lib/<package>/<exe>, an executable file.
    path = os.path.join(get_package_prefix(package), "lib", package, exe)
    assert os.path.isfile(path) and os.access(path, os.X_OK), path
    result = subprocess.run([path, "--help"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"usage: {script}"), result.stdout
    assert os.access(os.path.join(sys.prefix, "bin", script), os.X_OK)


def test_the_launch_file_uses_what_our_packages_have():
    # launch is not on PyPI, so the file cannot run here; what it takes from us must exist.
    path = os.path.join(get_package_share_directory("vsr_evolution"), "launch", "evolution.launch.py")
    with open(path) as f:
        tree = ast.parse(f.read())
    ours = [node for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module.startswith("vsr_")]
    assert ours
    for node in ours:
        module = importlib.import_module(node.module)
        assert all(hasattr(module, alias.name) for alias in node.names), ast.unparse(node)

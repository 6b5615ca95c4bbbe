"""Standard ament_python setup: builds with colcon in a ROS 2 workspace, or with pip."""
from glob import glob

from setuptools import find_packages, setup

package_name = "vsr_evolution"
# `ros2 run vsr_evolution <name>` and the console script `vsr-<name>` run the same entry point;
# scripts/<name> links to the wrapper that ros2 run finds in lib/vsr_evolution/.
executables = {
    "evolve": "vsr_evolution.cli.evolve:main",
    "launch": "vsr_evolution.cli.launch:main",
    "manager": "vsr_evolution.nodes.manager:main",
    "recorder": "vsr_evolution.nodes.recorder:main",
    "replay": "vsr_evolution.cli.replay:main",
    "analyze": "vsr_evolution.cli.analyze:main",
    "campaign": "vsr_evolution.cli.campaign:main",
}

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["campaign/presets/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("lib/" + package_name, [f"scripts/{exe}" for exe in executables]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="VSR evolution developers",
    maintainer_email="vsr@example.org",
    description=("Evolution side of the VSR system: bodies, the genetic algorithm, the reference run and the "
                 "population-manager node."),
    license="MIT",
    entry_points={
        "console_scripts": [f"vsr-{exe} = {entry}" for exe, entry in executables.items()],
    },
)

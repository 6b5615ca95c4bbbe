"""Standard ament_python setup: builds with colcon in a ROS 2 workspace, or with pip."""
from setuptools import find_packages, setup

package_name = "vsr_sim"
# `ros2 run vsr_sim <name>` and the console script `vsr-<name>` run the same entry point;
# scripts/<name> links to the wrapper that ros2 run finds in lib/vsr_sim/.
executables = {
    "episode": "vsr_sim.episode_cli:main",
    "worker": "vsr_sim.serving.worker_node:main",
    "assigner": "vsr_sim.serving.assigner_node:main",
}

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["worlds/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("lib/" + package_name, [f"scripts/{exe}" for exe in executables]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="VSR evolution developers",
    maintainer_email="vsr@example.org",
    description=("Evolution Gym side of the VSR system: the four tasks, the modular MLP brain, episodes, and the "
                 "simulation-worker node and the assigner node."),
    license="MIT",
    entry_points={
        "console_scripts": [f"vsr-{exe} = {entry}" for exe, entry in executables.items()],
    },
)

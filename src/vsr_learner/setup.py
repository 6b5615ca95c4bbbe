"""Standard ament_python setup: builds with colcon in a ROS 2 workspace, or with pip."""
from setuptools import find_packages, setup

package_name = "vsr_learner"
# `ros2 run vsr_learner <name>` and the console script `vsr-<name>` run the same entry point;
# scripts/<name> links to the wrapper that ros2 run finds in lib/vsr_learner/.
executables = {
    "archive": "vsr_learner.archive_node:main",
    "learn": "vsr_learner.learn_cli:main",
    "learner": "vsr_learner.learner_node:main",
}

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("lib/" + package_name, [f"scripts/{exe}" for exe in executables]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="VSR evolution developers",
    maintainer_email="vsr@example.org",
    description=("Learning side of the VSR system: GP-UCB Bayesian optimisation, the social-learning strategies, the "
                 "learner and sample-archive nodes."),
    license="MIT",
    entry_points={
        "console_scripts": [f"vsr-{exe} = {entry}" for exe, entry in executables.items()],
    },
)

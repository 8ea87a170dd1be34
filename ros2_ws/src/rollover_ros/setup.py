"""ament_python package rollover_ros for a full ROS 2 install (colcon build in ros2_ws).

`ros2 run rollover_ros sim_node | gait_server | sweep_manager`, `ros2 launch rollover_ros
rollover.launch.py`. The PyPI set-up of this repository does not use this file (it installs the
same modules with `pip install -e .` and starts them with `rollover-launch`).
"""
from glob import glob

from setuptools import setup

PACKAGE = "rollover_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="rollover maintainers",
    maintainer_email="rollover@example.com",
    description="ROS 2 nodes of the rollover passive walker",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = rollover_ros.sim_node:main",
            "gait_server = rollover_ros.gait_server:main",
            "sweep_manager = rollover_ros.sweep_manager:main",
            "launcher = rollover_ros.launcher:main",
        ],
    },
)

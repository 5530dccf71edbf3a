from glob import glob

from setuptools import find_packages, setup

package_name = "clutch_sim_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/can", glob("config/can/*")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/bags", glob("bags/*.csv") + glob("bags/*.mcap") + glob("bags/*.md")),
    ],
    install_requires=["setuptools", "numpy", "scipy", "pyyaml", "numba", "python-can", "cantools", "mcap",
                      "mcap-ros2-support", "matplotlib", "tqdm", "pyarrow"],
    zip_safe=True,
    maintainer="clutch_sim_ros developers",
    maintainer_email="dev@clutch-sim.local",
    description="ROS 2 hardware-in-the-loop simulator of an electro-hydraulic wet clutch, with model-vs-bench diagnosis",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "clutch-sim = clutch_sim_ros.cli:main",
            "valve_plant = clutch_sim_ros.nodes.plant_node:main",
            "tcu_controller = clutch_sim_ros.nodes.controller_node:main",
            "bench_replay = clutch_sim_ros.nodes.replay_node:main",
            "can_bridge = clutch_sim_ros.nodes.can_bridge_node:main",
            "recorder = clutch_sim_ros.nodes.recorder_node:main",
        ],
    },
)

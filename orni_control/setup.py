"""ROS package ``orni_control`` (ament_python): the MRAC controller and pilot, and their nodes."""
from setuptools import find_packages, setup

package_name = "orni_control"

#: `ros2 run orni_control <exe>` executables: name -> module:function.
#: Adding an executable is one line here (then `make venv` or `colcon build`).
EXECUTABLES = {
    "mrac": "orni_control.nodes:mrac",
    "pilot": "orni_control.nodes:pilot",
}

setup(
    name=package_name,
    version="0.1.0",
    description="MRAC adaptive pitch-rate controller and pilot command generator for the Slow Hawk ornithopter",
    license="Apache-2.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in EXECUTABLES.items()]},
)

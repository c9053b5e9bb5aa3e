"""ROS package ``orni_sim`` (ament_python): the plant model and its nodes."""
from setuptools import find_packages, setup

package_name = "orni_sim"

#: `ros2 run orni_sim <exe>` executables: name -> module:function.
#: Adding an executable is one line here (then `make venv` or `colcon build`).
EXECUTABLES = {
    "plant": "orni_sim.nodes:plant",
}

setup(
    name=package_name,
    version="0.1.0",
    description="Slow Hawk ornithopter plant: pure numpy flight model and thin rclpy nodes",
    license="Apache-2.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    # the loopback Fast DDS profile (orni_sim.ros.network) and the aircraft file slowhawk.yaml
    # (orni_sim.base.resources.aircraft_file): inside the package, so that they are found from an editable
    # install, the venv and a colcon install alike; a copy of the profile in share/ for
    # FASTDDS_DEFAULT_PROFILES_FILE
    package_data={package_name: ["config/*.xml", "config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["orni_sim/config/fastdds_loopback.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in EXECUTABLES.items()]},
)

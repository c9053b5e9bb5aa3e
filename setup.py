"""ROS package ``orni`` (ament_python): the orchestration layer, python package ``orni/``.

Only ``orni`` is packaged here.  ``orni_sim`` and ``orni_control`` are their own
ROS packages (orni_sim/setup.py, orni_control/setup.py); colcon builds them
separately and tools/bootstrap.py pip-installs each one on its own, so nothing
is installed twice.
"""
import os
import shutil
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install import install

package_name = "orni"

#: the command-line interface, on PATH (<prefix>/bin/orni; also `ros2 run orni orni`)
CLI = {
    "orni": "orni.cli:main",
}
#: `ros2 run orni <exe>` executables: name -> module:function (adding one is one line)
EXECUTABLES = {
    "recorder": "orni.nodes.recorder_node:main",
    "viewer": "orni.nodes.viewer_node:main",
}


def config_data_files():
    """config/**  ->  share/orni/config/** (orni_sim.base.resources.config_dir() finds it there).  A link
    (config/slowhawk.yaml -> orni_sim's package data) is not copied: its file ships with its package."""
    out = {}
    for path in sorted(glob(os.path.join("config", "**", "*"), recursive=True)):
        if os.path.isfile(path) and not os.path.islink(path) and "__pycache__" not in path:
            out.setdefault(os.path.join("share", package_name, os.path.dirname(path)), []).append(path)
    return sorted(out.items())


class InstallWithCli(install):
    """colcon/ament_python: setup.cfg sends every script to <prefix>/lib/orni (where
    `ros2 run` looks); this also copies the CLI to <prefix>/bin so that `orni` is on PATH
    after `source install/setup.bash`.  (pip ignores setup.cfg and puts scripts in bin/.)"""

    def run(self):
        super().run()
        scripts_dir = os.path.abspath(self.install_scripts)
        bin_dir = os.path.join(os.path.abspath(self.install_base), "bin")
        if os.path.normpath(scripts_dir) == os.path.normpath(bin_dir):
            return
        os.makedirs(bin_dir, exist_ok=True)
        for name in CLI:
            src = os.path.join(scripts_dir, name)
            if os.path.isfile(src):
                shutil.copy2(src, os.path.join(bin_dir, name))


setup(
    name=package_name,
    version="0.1.0",
    description="orni: Slow Hawk ornithopter SIL stack -- CLI, launcher, campaign, recorder, viewer, reports",
    license="Apache-2.0",
    packages=find_packages(include=["orni", "orni.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        *config_data_files(),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    cmdclass={"install": InstallWithCli},
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in {**CLI, **EXECUTABLES}.items()]},
)

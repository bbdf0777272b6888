"""The ament_python package ``viden_ros``: ``ros2 run viden_ros viden_runner`` and its launch and parameters files.

The node is ``viden.deploy.ros2`` of the viden Python package, which must be installed in the Python that runs
ROS 2 (``pip install -e <repository>``); this package only gives a colcon workspace its executable, the launch
file and the parameters file. How to build and run it: docs/deploy.md.
"""

from glob import glob

from setuptools import setup

PACKAGE = "viden_ros"

setup(
    name=PACKAGE,
    version="0.1.0",  # viden's version (package.xml says the same)
    packages=[],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="ViDEN navigation policy runner node",
    license="Apache-2.0",
    entry_points={"console_scripts": ["viden_runner = viden.deploy.ros2:main"]},
)

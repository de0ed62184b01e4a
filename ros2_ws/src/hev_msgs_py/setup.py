"""ament_python package definition for hev_msgs_py (colcon build and pip install -e both use it)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "hev_msgs_py"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: []},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["numpy"],
    zip_safe=False,
    maintainer="hev-ems maintainers",
    maintainer_email="maintainers@hev-ems.invalid",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "bag_recorder = hev_msgs_py.nodes.bag_recorder:main",
        "bag_player = hev_msgs_py.nodes.bag_player:main",
    ]},
)

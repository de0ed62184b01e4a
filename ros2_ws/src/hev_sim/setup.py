"""ament_python package definition for hev_sim (colcon build and pip install -e both use it)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "hev_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={"hev_sim.cycles": ["data/*.csv", "data/NOTICE*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["numpy", "scipy", "gymnasium"],
    zip_safe=False,
    maintainer="hev-ems maintainers",
    maintainer_email="maintainers@hev-ems.invalid",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "cycle_player = hev_sim.nodes.cycle_player:main",
        "vehicle_sim = hev_sim.nodes.vehicle_sim:main",
        "vehicle_sim_managed = hev_sim.nodes.vehicle_sim_managed:main",   # lifecycle node
        "live_speed_source = hev_sim.nodes.live_speed_source:main",
        "hev-baselines = hev_sim.control.baselines.cli:main",
    ]},
)

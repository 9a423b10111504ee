"""ament_python package: planning core, planner node and the offline CLI."""

from glob import glob

from setuptools import find_packages, setup

package_name = "probe_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("probe_planner/config/*.yaml")),
    ],
    package_data={
        package_name: [
            "config/*.yaml",
            "objects/*.stl",
            "objects/*.ply",
            "objects/*.obj",
            "objects/*.md",
        ]
    },
    include_package_data=True,
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="Probe cell developers",
    maintainer_email="dev@example.invalid",
    description="Dexterous four-probe micromanipulation planning with adhesion.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "probe-plan = probe_planner.cli.plan:main",
            "probe-layout = probe_planner.cli.layout:main",
            "probe-planner = probe_planner.node:main",
            "probe-plan-client = probe_planner.client:main",
        ],
    },
)

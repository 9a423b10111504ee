"""ament_python package: the driver interface of the probe cell (any driver uses it)."""

from setuptools import find_packages, setup

package_name = "probe_driver"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="Probe cell developers",
    maintainer_email="dev@example.invalid",
    description="Driver interface of the four-probe cell: plan records, validation, trajectories.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "probe-trajectory-bridge = probe_driver.bridge_node:main",
        ],
    },
)

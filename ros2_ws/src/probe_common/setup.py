"""ament_python package: the shared vocabulary of the cell's packages."""

from glob import glob

from setuptools import find_packages, setup

package_name = "probe_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("probe_common/config/*.yaml")),
    ],
    package_data={package_name: ["config/*.yaml"]},
    include_package_data=True,
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="Probe cell developers",
    maintainer_email="dev@example.invalid",
    description="Shared vocabulary of the probe cell: rotations, units, states, probe layout.",
    license="Apache-2.0",
)

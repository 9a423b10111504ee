"""ament_python package: the cell's executive (the /reorient action, closed loop)."""

from setuptools import find_packages, setup

package_name = "probe_executive"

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
    description="Closed-loop executive: the /reorient action, replanning from the measured pose.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "probe-executive = probe_executive.node:main",
        ],
    },
)

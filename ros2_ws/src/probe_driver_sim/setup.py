"""ament_python package: the simulated probe driver (four XYZ stages)."""

from setuptools import find_packages, setup

package_name = "probe_driver_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    # The default driver configuration ships inside the package (read via importlib.resources
    # semantics from the module directory), for editable, pip and colcon installs alike.
    package_data={package_name: ["config/*.yaml", "profiles/*.yaml"]},
    include_package_data=True,
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="Probe cell developers",
    maintainer_email="dev@example.invalid",
    description="Simulated four-probe XYZ stage driver that executes manipulation plans.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "probe-driver-sim = probe_driver_sim.node:main",
            "probe-vision-sim = probe_driver_sim.vision_node:main",
        ],
    },
)

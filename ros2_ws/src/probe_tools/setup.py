"""ament_python package: tooling of the probe cell (benchmarks, generated parts, harness)."""

from setuptools import find_packages, setup

package_name = "probe_tools"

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
    description="Tooling of the four-probe cell: benchmarks, generated parts, process harness.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "probe-parts = probe_tools.parts:main",
            "probe-bench = probe_tools.bench:main",
            "probe-bench-load = probe_tools.load_bench:main",
        ],
    },
)

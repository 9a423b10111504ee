"""ament_python package: MCAP recorder, replay and review of the probe cell."""

from setuptools import find_packages, setup

package_name = "probe_cell"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # The review page's script and style, and the vendored three.js it inlines.
    package_data={package_name: ["web/*.js", "web/*.css", "vendor/three/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="Probe cell developers",
    maintainer_email="dev@example.invalid",
    description="MCAP recorder, replay and review of the four-probe micromanipulation cell.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "probe-recorder = probe_cell.recorder:main",
            "probe-mcap-recover = probe_cell.mcap_io.recover:main",
            "probe-replay = probe_cell.replay:main",
            "probe-review = probe_cell.review.render:main",
            "probe-scene = probe_cell.scene_node:main",
            "probe-cell = probe_cell.cell:main",
        ],
    },
)

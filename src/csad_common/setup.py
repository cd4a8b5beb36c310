from glob import glob

from setuptools import find_packages, setup

package_name = "csad_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="csad-dp developers",
    maintainer_email="csad-dp@example.org",
    description="ROS 2 helpers shared by the csad-dp nodes: parameters from config dataclasses, diagnostics, QoS, executors, message conversion.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [

        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = "csad_plant"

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
    description="The noisy CSAD plant standing in for Qualisys and the thrusters.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "plant=csad_plant.node:main",
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = "csad_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config/profiles", glob("config/profiles/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="csad-dp developers",
    maintainer_email="csad-dp@example.org",
    description="The closed loop: profiles, the offline twin, the thesis campaign.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "twin=csad_bringup.twin:main",
            "campaign=csad_bringup.campaign:main",
            "study=csad_bringup.study:main",
            "calibrate=csad_bringup.calibrate:main",
        ],
    },
)

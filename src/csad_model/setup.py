from glob import glob

from setuptools import find_packages, setup

package_name = "csad_model"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config/vessel", glob("config/vessel/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="csad-dp developers",
    maintainer_email="csad-dp@example.org",
    description="The CSAD 3-DOF vessel model",
    license="Apache-2.0",
)

from setuptools import find_packages, setup

package_name = "csad_thrusters"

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
    description="CSAD's six azimuth thrusters: thrust allocation, thruster dynamics and "
                "failures, the allocator node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "allocator=csad_thrusters.node:main",
            "topspeed=csad_thrusters.topspeed:main",
            "plot=csad_thrusters.plot:main",
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = "csad_estimator"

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
    description="Frozen-signal-aware velocity estimator, lab-style bags and bag replay.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "estimator=csad_estimator.node:main",
            "replay=csad_estimator.replay:main",
            "convert_logs=csad_estimator.convert:main"
        ],
    },
)

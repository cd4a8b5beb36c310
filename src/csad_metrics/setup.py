from glob import glob

from setuptools import find_packages, setup

package_name = "csad_metrics"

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
    description="IAE / IAEW / IADC metrics, the MCAP recorder, evaluation and plots.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "metrics=csad_metrics.node:main",
            "evaluate=csad_metrics.evaluate:main",
            "record=csad_metrics.record:main",
            "plot=csad_metrics.plot:main",
            "reindex=csad_metrics.reindex:main",
            "live=csad_metrics.live:main"
        ],
    },
)

from setuptools import find_packages, setup

package_name = "symrl_common"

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
    maintainer="symrl developers",
    maintainer_email="dev@symrl.example.org",
    description="Control-path QoS, the control-path spin helper, node main() and process helpers shared by symrl's nodes.",
    license="Apache-2.0",
)

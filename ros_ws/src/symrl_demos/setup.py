from setuptools import find_packages, setup

package_name = "symrl_demos"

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
    description="The stories of symrl end to end: demo (the simulated arm), rig (the pendulum rig) and robot "
                "(a ros2_control robot).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "demo = symrl_demos.demo:main",
            "rig = symrl_demos.rig:main",
            "robot = symrl_demos.robot:main",
        ],
    },
)

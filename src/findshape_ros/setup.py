from setuptools import find_packages, setup

PACKAGE = "findshape_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    description=(
        "The FindShape Fleet ROS 2 suite: topic table, message layouts, parameters, the sim, "
        "language, policy and collect nodes, the bag recorder and the tools."
    ),
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["data/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=[
        "numpy",
        "rosbags",
        "mcap",
        "findshape_sim",
        "findshape_language",
        "findshape_policy",
    ],
    python_requires=">=3.10",
    zip_safe=True,
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = findshape_ros.entry:sim_node",
            "language_node = findshape_ros.entry:language_node",
            "policy_node = findshape_ros.entry:policy_node",
            "collect_node = findshape_ros.entry:collect_node",
            "instruct = findshape_ros.tools.instruct:main",
            "echo = findshape_ros.tools.echo:main",
            "bag_to_gif = findshape_ros.tools.bag_to_gif:main",
            "bag = findshape_ros.bag:main",
        ],
    },
)

from setuptools import find_packages, setup

PACKAGE = "findshape_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    description=(
        "The FindShape grid world: batched core, Gymnasium and PettingZoo APIs, rendering"
        ", baselines and the simulator node."
    ),
    packages=find_packages(exclude=["test"]),
    package_data={
        PACKAGE: [
            "data/*",
            "data/instructions/*.json",
            "data/instructions/operator/*.json",
            "data/instructions/operator_b/*.json",
            "data/instructions/operator_c/*.json",
            "data/instructions/operator_d/*.json",
        ]
    },
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["numpy", "numba", "gymnasium", "pettingzoo", "pillow"],
    python_requires=">=3.10",
    zip_safe=True,
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = findshape_sim.sim_node:main",
            "collect_node = findshape_sim.collect_node:main",
            "instruct = findshape_sim.tools.instruct:main",
            "echo = findshape_sim.tools.echo:main",
            "bag_to_gif = findshape_sim.tools.bag_to_gif:main",
            "bag = findshape_sim.bag:main",
        ],
    },
)

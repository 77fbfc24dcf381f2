from setuptools import find_packages, setup

PACKAGE = "findshape_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    description=(
        "The FindShape grid world: batched core, Gymnasium and PettingZoo APIs, rendering"
        ", baselines and evaluation."
    ),
    packages=find_packages(exclude=["test"]),
    package_data={
        PACKAGE: [
            "data/*",
            "data/instructions/*.json",
            "data/instructions/operator*/*.json",  # every operator set (operator_f was missed)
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
)

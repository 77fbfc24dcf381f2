from setuptools import find_packages, setup

PACKAGE = "findshape_policy"

setup(
    name=PACKAGE,
    version="0.1.0",
    description=(
        "Gated actor-critic policy with LSTM memory for the FindShape fleet: model, train"
        "ing and evaluation."
    ),
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["data/*", "data/default/*", "data/compositional/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=[
        "numpy",
        "torch==2.13.0",
        "safetensors",
        "tqdm",
        "matplotlib",
        "findshape_sim",
        "findshape_language",
    ],
    python_requires=">=3.10",
    zip_safe=True,
    license="Apache-2.0",
)

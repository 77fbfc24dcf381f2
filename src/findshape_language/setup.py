from setuptools import find_packages, setup

PACKAGE = "findshape_language"

setup(
    name=PACKAGE,
    version="0.1.0",
    description=(
        "The FindShape reader (instruction text -> a task or a refusal), its text encoder, "
        "the gating modules."
    ),
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["data/*", "data/reader/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["numpy", "torch==2.13.0", "transformers", "safetensors", "findshape_sim"],
    python_requires=">=3.10",
    zip_safe=True,
    license="Apache-2.0",
)

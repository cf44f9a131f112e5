"""Build of Stage IV's compiled kernels (everything else is in pyproject.toml).

The extension is optional: where no C compiler is found the package installs without it and
Stage IV runs its NumPy code, with the same results (``anytimefusion.method.fusion._native``).
``-ffp-contract=off`` keeps the compiler from fusing a multiply and an add, which would round
differently from NumPy.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "anytimefusion.method.fusion._kernels",
            sources=["common/anytimefusion/method/fusion/_kernels.c"],
            extra_compile_args=[
                "-O3",
                "-ffp-contract=off",
                "-fno-fast-math",
                "-fno-math-errno",
                "-std=c11",
            ],
            optional=True,
        )
    ]
)

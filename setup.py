"""The one compiled part of photogeom; everything else is declared in pyproject.toml.

photogeom.parallelogram._direct is van den Heuvel's (1997) direct solution as one loop over a batch,
and the least-squares refinement of the default call (src/photogeom/parallelogram/_direct.c): plain
C and the Python C API, no other library. pip builds it with the machine's C compiler when it
installs the package.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "photogeom.parallelogram._direct",
            sources=["src/photogeom/parallelogram/_direct.c"],
            extra_compile_args=[
                "-O3",
                "-std=gnu11",
                "-fno-math-errno",
                "-fno-trapping-math",
                "-Wall",
                "-Wextra",
            ],
        )
    ]
)

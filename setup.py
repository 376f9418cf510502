"""Builds the compiled dynamics kernel of the robot model.

The kernel is a plain C library (no Python C-API), loaded with ctypes, so the
same shared object also travels inside the FMUs and works in any host Python.
"""
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "flexlambda.model._robot_kernel",
            sources=["src/flexlambda/model/kernel/robot_kernel.c"],
            extra_compile_args=["-O3", "-std=c99", "-fno-math-errno"],
        )
    ]
)

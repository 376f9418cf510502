"""Builds the two compiled pieces: the robot model's dynamics kernel and the master's step loop.

Both are plain C libraries (no Python C-API), loaded with ctypes: the kernel
travels inside the FMUs and works in any host Python; the step loop
(cosim/kernel/exchange_loop.c) must reproduce the Python loop's arithmetic
exactly, hence -ffp-contract=off.
"""
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "flexlambda.model._robot_kernel",
            sources=["src/flexlambda/model/kernel/robot_kernel.c"],
            extra_compile_args=["-O3", "-std=c99", "-fno-math-errno"],
        ),
        Extension(
            "flexlambda.cosim._exchange_loop",
            sources=["src/flexlambda/cosim/kernel/exchange_loop.c"],
            extra_compile_args=["-O2", "-std=c99", "-ffp-contract=off"],
        ),
    ]
)

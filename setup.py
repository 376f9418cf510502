"""Builds the compiled pieces: the robot model's dynamics kernel, the master's step loop and the
FMUs' batched get/set.

The kernel and the step loop are plain C libraries (no Python C-API), loaded
with ctypes: the kernel travels inside the FMUs and works in any host Python;
the step loop (cosim/master/kernel/exchange_loop.c) must reproduce the Python loop's
arithmetic exactly, hence -ffp-contract=off; its stop-request watchdog
(kernel/stop_watchdog.c) is a POSIX thread. The batched get/set
(cosim/pythonfmu_compat/kernel/batch_calls.c) is a Python extension on the limited API, so it
loads in any CPython from 3.10 on; it is optional: without it the FMUs take
the same path in Python. The FMU launcher (cosim/pythonfmu_compat/kernel/fmu_launcher.c) is a plain C
library with libc, libdl and libpthread only, shipped as the binary of our pythonfmu FMUs on Linux.

The project's own files, ssp/ (the system and its parameter sets) and fmus/
(the FMU adapters and the C LuGre source FMU), stay at the top of the
repository, where users edit them; a wheel carries a copy of them as the data
folder ``flexlambda_project/`` beside the package, where
flexlambda.robot.project finds them in an installed copy. Beside, not inside:
none of it is part of what an FMU bundles.
"""
import shutil
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
PROJECT_FOLDERS = ("ssp", "fmus")  # copied into the wheel's flexlambda_project/
PROJECT_DATA = "flexlambda_project"  # flexlambda.robot.project.INSTALLED_DATA names it too
LUGRE = "fmus/c/LuGreFriction/sources"  # the C LuGre (its source FMU's), compiled into the kernel too


class BuildWithProjectFiles(build_py):
    """build_py that also copies ssp/ and fmus/ into the wheel (an editable install reads them in place)."""

    def run(self):
        super().run()
        if self.editable_mode:
            return
        for folder in PROJECT_FOLDERS:
            target = Path(self.build_lib) / PROJECT_DATA / folder
            shutil.rmtree(target, ignore_errors=True)
            shutil.copytree(ROOT / folder, target, ignore=shutil.ignore_patterns("__pycache__", "*.py[co]"))


setup(
    cmdclass={"build_py": BuildWithProjectFiles},
    ext_modules=[
        Extension(
            "flexlambda.robot.model._robot_kernel",
            sources=["src/flexlambda/robot/model/kernel/" + name for name in (
                "robot_kernel.c", "blob.c", "sensors.c", "loads.c", "estimator.c", "controller_block.c",
                "disturbance_filter.c", "tracking_law.c", "friction_drives.c", "coupled_span.c")]
            + [LUGRE + "/lugre.c"],
            include_dirs=[LUGRE],
            depends=["src/flexlambda/robot/model/kernel/" + name for name in ("robot_blocks.h", "matvec.h",
                                                                               "friction_drives.h")]
            + [LUGRE + "/lugre.h"],
            extra_compile_args=["-O3", "-std=c99", "-fno-math-errno"],
        ),
        Extension(
            "flexlambda.cosim.master._exchange_loop",
            sources=["src/flexlambda/cosim/master/kernel/exchange_loop.c",
                     "src/flexlambda/cosim/master/kernel/stop_watchdog.c"],
            extra_compile_args=["-O2", "-std=c99", "-ffp-contract=off", "-pthread"],
            extra_link_args=["-pthread"],
        ),
        Extension(
            "flexlambda.cosim.pythonfmu_compat._fmu_launcher",
            sources=["src/flexlambda/cosim/pythonfmu_compat/kernel/fmu_launcher.c"],
            extra_compile_args=["-O2", "-std=c99"],
            libraries=["dl", "pthread"],
        ),
        Extension(
            "flexlambda.cosim.pythonfmu_compat._batch_calls",
            sources=["src/flexlambda/cosim/pythonfmu_compat/kernel/batch_calls.c"],
            extra_compile_args=["-O2", "-std=c99"],
            py_limited_api=True,
            optional=True,
        ),
    ]
)

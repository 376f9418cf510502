"""flexlambda: FMI co-simulation of a very flexible parallel lambda robot.

Inside this package every import is relative, so the FMU builder can bundle
it under a private name (two FMUs with different bundled versions then never
collide in one interpreter's ``sys.modules``).
"""

import os

__version__ = "0.1.0"

# One BLAS thread unless the user chose otherwise, set before numpy loads (the command line does it
# at start, the study's workers start so, and importing this package does it for a script or a host
# that imports it before numpy): the robot's matrices are small, so a thread pool costs more than it
# saves, and LAPACK then rounds the same way in every command, process and worker: a run, a sweep's
# row and the paper's run of the same point agree to the bit, and the tables the user's cache keeps
# (the feedforward, the link's modes; their keys do not name the BLAS) are those every process
# computes. A table written by a process with several BLAS threads differs in its last digits.
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def blas_environment() -> dict[str, str]:
    """The BLAS thread variables as flexlambda runs: each as this process has it, else 1."""
    return {name: os.environ.get(name, "1") for name in BLAS_THREADS}


os.environ.update(blas_environment())

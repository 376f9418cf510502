"""flexlambda: FMI co-simulation of a very flexible parallel lambda robot.

Inside this package every import is relative, so the FMU builder can bundle
it under a private name (two FMUs with different bundled versions then never
collide in one interpreter's ``sys.modules``).
"""

__version__ = "0.1.0"

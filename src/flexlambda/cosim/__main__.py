"""``python -m flexlambda.cosim``: the core's commands (run, validate, serve), no application."""
import sys

from .command_line import main

sys.exit(main())

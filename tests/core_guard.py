"""A pytest plugin for a run of the core's tests alone (tests/test_layout.py runs it).

From the start of the session any import of the robot application fails, and
at its end the plugin writes which tests ran, which failed and which modules of
the application are in ``sys.modules`` to the JSON file $CORE_GUARD_REPORT.
"""
import importlib.abc
import json
import os
import sys

APPLICATION = "flexlambda.robot"


class _RefuseApplication(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == APPLICATION or name.startswith(APPLICATION + "."):
            raise ModuleNotFoundError(f"the core's tests imported the application ({name})", name=name)
        return None


def pytest_configure(config):
    sys.meta_path.insert(0, _RefuseApplication())


def pytest_sessionfinish(session, exitstatus):
    loaded = sorted(name for name in sys.modules if name == APPLICATION or name.startswith(APPLICATION + "."))
    report = {"collected": session.testscollected, "failed": session.testsfailed, "exitstatus": int(exitstatus),
              "application_modules": loaded}
    with open(os.environ["CORE_GUARD_REPORT"], "w") as handle:
        json.dump(report, handle)

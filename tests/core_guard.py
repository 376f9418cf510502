"""The core's tests run without the robot application: every test under tests/cosim is guarded.

While such a test runs, the application's modules are out of ``sys.modules``
(a worker may have imported them for a robot test before) and any import of
them fails, so a core test that needed the application fails, whatever ran
before it in the same process; afterwards they are put back.
"""
import importlib.abc
import sys

APPLICATION = "flexlambda.robot"


def is_application(name: str) -> bool:
    return name == APPLICATION or name.startswith(APPLICATION + ".")


class RefuseApplication(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if is_application(name):
            raise ModuleNotFoundError(f"the core's tests imported the application ({name})", name=name)
        return None


class guarded:
    """``with guarded():`` the application can neither be found in sys.modules nor imported."""

    def __enter__(self):
        self.hidden = {name: sys.modules.pop(name) for name in list(sys.modules) if is_application(name)}
        self.finder = RefuseApplication()
        sys.meta_path.insert(0, self.finder)
        return self

    def __exit__(self, *exc):
        sys.meta_path.remove(self.finder)
        self.leaked = sorted(name for name in sys.modules if is_application(name))
        for name in self.leaked:
            del sys.modules[name]
        sys.modules.update(self.hidden)
        return False

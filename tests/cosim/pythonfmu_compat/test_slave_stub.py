"""The slave module pythonfmu's wrapper names is a stub (cosim/fmu/builder.py, wrapper_guard.py point 1).

The wrapper's findClass imports the slave module and then compiles and runs
its source a second time at every instantiation; the stub keeps that second
run to a few lines: the adapter, a module of its own, is neither compiled
nor run again.
"""
import ast
import json
import subprocess
import sys

import pytest

from c_host import extract

# findClass's second run, as the wrapper does it: the module imported, its source compiled
# and run with the module's dict as globals and fresh locals.
SECOND_RUN = r'''
import builtins, importlib, json, sys
resources, name = sys.argv[1], sys.argv[2]
sys.path.insert(0, resources)
module = importlib.import_module(name)
ran = []  # the classes the second run builds


def build_class(function, class_name, *args, **kwargs):
    ran.append(class_name)
    return builtins.__build_class__(function, class_name, *args, **kwargs)


module.__dict__["__builtins__"] = dict(vars(builtins), __build_class__=build_class)
local = {}
exec(compile(open(f"{resources}/{name}.py").read(), name, "exec"), module.__dict__, local)
print(json.dumps({"classes_built": ran, "locals": {key: value is getattr(module, key) for key, value in local.items()},
                  "left_in_sys_modules": [n for n in (name, name + "_adapter") if n in sys.modules]}))
'''


@pytest.fixture(scope="module")
def resources(integrator_fmu, tmp_path_factory):
    return extract(integrator_fmu, tmp_path_factory.mktemp("integrator_stub")) / "resources"


def test_the_slave_module_only_imports_the_class_from_its_adapter(resources):
    name = (resources / "slavemodule.txt").read_text().strip()
    tree = ast.parse((resources / f"{name}.py").read_text())
    assert not [node for node in ast.walk(tree) if isinstance(node, (ast.ClassDef, ast.FunctionDef))]
    imported = [node for node in tree.body if isinstance(node, ast.ImportFrom) and node.module == f"{name}_adapter"]
    assert [alias.name for node in imported for alias in node.names] == ["Integrator"]
    assert (resources / f"{name}_adapter.py").is_file()


def test_the_wrappers_second_run_builds_no_class_and_finds_the_imported_one(resources):
    name = (resources / "slavemodule.txt").read_text().strip()
    run = subprocess.run([sys.executable, "-c", SECOND_RUN, str(resources), name], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)
    # Nothing of the adapter ran again, the one class left is the module's own (the wrapper's pick), and
    # the next instantiation imports both modules afresh (wrapper_guard, point 3).
    assert found == {"classes_built": [], "locals": {"Integrator": True}, "left_in_sys_modules": []}

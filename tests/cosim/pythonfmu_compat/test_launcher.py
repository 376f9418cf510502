"""Our pythonfmu FMUs in a host that is not a Python process (flexlambda/cosim/pythonfmu_compat/launcher.py).

A small C host (tests/data/c_host/fmi2_host.c) dlopens the FMU's binary,
instantiates, steps, frees, unloads and exits, started with an empty
environment. pythonfmu's own binary fails there with an undefined symbol;
ours finds the build's Python, or says in one line what it needs and how to
provide it, and never crashes.
"""
import sys
import sysconfig
from pathlib import Path

import pytest

from c_host import CHost, extract

if not sys.platform.startswith("linux"):
    pytest.skip("the launcher is built for Linux", allow_module_level=True)

RUNS = 4
SONAME = sysconfig.get_config_var("INSTSONAME")
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR") or "/") / (SONAME or "-")
Y_AFTER_10_STEPS = 0.055  # Integrator with u = 0: y = 1e-3 * (1 + ... + 10)


@pytest.fixture(scope="module")
def host(request):
    return CHost.compile(Path(request.config.cache.mkdir("flexlambda_c_host")))


@pytest.fixture(scope="module")
def unpacked(integrator_fmu, tmp_path_factory):
    return extract(integrator_fmu, tmp_path_factory.mktemp("integrator_unpacked"))


def _needs(fmu_dir: Path) -> dict[str, str]:
    text = (fmu_dir / "binaries" / "linux64" / "Integrator.needs").read_text()
    return dict(line.split("=", 1) for line in text.splitlines())


def test_the_fmu_records_what_it_needs(unpacked):
    import numpy

    needs = _needs(unpacked)
    assert needs["wrapped"] == "Integrator.pythonfmu.so"
    assert needs["python"] == f"{sys.version_info.major}.{sys.version_info.minor}"
    assert needs["libpython"] == SONAME
    assert f"numpy {numpy.__version__}" in needs["packages"] and needs["modules"].split() == ["numpy"]
    # the Integrator's modules import numpy, not scipy: only what the slave reaches is named
    assert "scipy" not in needs["packages"]


def test_pythonfmus_own_binary_fails_with_an_undefined_symbol(host, unpacked):
    """What a C host met before: the wrapper is not linked to libpython."""
    run = host.run(unpacked, binary="Integrator.pythonfmu.so")
    assert run.returncode == 2
    assert "undefined symbol: _Py" in run.stderr


@pytest.mark.slow
@pytest.mark.skipif(not LIBPYTHON.is_file(), reason="this Python has no shared libpython")
def test_an_empty_environment_runs_on_the_builds_python(host, unpacked):
    """The build's libpython is where it was: the launcher loads it and starts the interpreter."""
    runs = [host.run(unpacked, vrs=[2]) for _ in range(RUNS)]
    assert [r.returncode for r in runs] == [0] * RUNS, runs[0].stderr[-800:]
    assert all(r.values()[2] == pytest.approx(Y_AFTER_10_STEPS, abs=1e-12) for r in runs)


@pytest.mark.slow
@pytest.mark.skipif(not LIBPYTHON.is_file(), reason="this Python has no shared libpython")
def test_libpython_preloaded_with_pythonhome_and_pythonpath(host, unpacked):
    env = {"LD_PRELOAD": str(LIBPYTHON), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": sysconfig.get_paths()["purelib"]}
    runs = [host.run(unpacked, vrs=[2], env=env) for _ in range(RUNS)]
    assert [r.returncode for r in runs] == [0] * RUNS, runs[0].stderr[-800:]
    assert all(r.values()[2] == pytest.approx(Y_AFTER_10_STEPS, abs=1e-12) for r in runs)


def _with_needs(unpacked: Path, tmp_path: Path, **changes) -> Path:
    """A copy of the FMU whose .needs names another Python: the FMU on a machine without its Python."""
    import shutil

    copy = tmp_path / "fmu"
    shutil.copytree(unpacked, copy)
    needs = {**_needs(unpacked), **changes}
    (copy / "binaries" / "linux64" / "Integrator.needs").write_text("".join(f"{k}={v}\n" for k, v in needs.items()))
    return copy


def _one_clear_line(run) -> str:
    assert run.returncode == 3, (run.returncode, run.stderr[-800:])  # instantiation failed; no crash, no abort
    first = run.stderr.splitlines()[0]
    assert first.startswith("Integrator: ")
    assert "undefined symbol" not in run.stderr and "Fatal Python error" not in run.stderr
    assert f"log 3 logStatusError: {first}" in run.stdout  # the same line through the FMI logger
    return first


def test_without_the_fmus_python_the_first_message_says_what_it_needs(host, unpacked, tmp_path):
    fmu = _with_needs(unpacked, tmp_path, libpython="libpython3.99.so.1.0", python="3.99",
                      libpython_path="/nonexistent/lib/libpython3.99.so.1.0")
    line = _one_clear_line(host.run(fmu))
    assert "no Python in this host process and none could be loaded" in line
    assert "needs libpython3.99.so.1.0 (Python 3.99) with numpy " in line
    assert "LD_PRELOAD=/path/to/libpython3.99.so.1.0" in line and "FLEXLAMBDA_LIBPYTHON" in line
    assert "PYTHONHOME=" in line and "PYTHONPATH=" in line


def test_a_pythonhome_without_a_standard_library_is_one_line_not_a_fatal_error(host, unpacked):
    line = _one_clear_line(host.run(unpacked, env={"PYTHONHOME": "/nonexistent"}))
    assert "Python could not start" in line and "'/nonexistent/lib/python" in line


def test_a_python_without_a_needed_package_names_it(host, unpacked, tmp_path):
    """The FMU's Python found and started, but a package it imports is not there."""
    fmu = _with_needs(unpacked, tmp_path, packages="numpy 2, no_such_package 1.0", modules="numpy no_such_package")
    line = _one_clear_line(host.run(fmu))
    assert f"the Python at {sys.base_prefix} (sys.prefix) cannot import no_such_package " \
           "(No module named 'no_such_package')" in line
    assert "with numpy 2, no_such_package 1.0" in line


def test_a_python_host_only_forwards(integrator_fmu):
    """In a Python process the launcher uses the interpreter there (the master's tests run through it)."""
    import fmpy

    result = fmpy.simulate_fmu(str(integrator_fmu), stop_time=1.0, output_interval=0.1, output=["y"])
    assert result["y"][-1] == pytest.approx(Y_AFTER_10_STEPS, abs=1e-12)

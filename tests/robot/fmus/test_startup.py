"""What a run of the robot FMUs loads: a rare path's imports only when that path runs.

scipy.integrate (the feedforward's stable inversion) is needed only when the
feedforward cache misses, scipy.optimize (the equilibrium under in-plane
gravity) only when g_y != 0; scipy.linalg only where the modal reduction runs
(a miss of the modes' cache: tests/robot/test_quick_run.py), not when the
library's modules are imported. Bench: bench/bench_startup.py.
"""
import json
import subprocess
import sys

MODULES_AT_EXIT = """
import atexit, json, sys
atexit.register(lambda: print(json.dumps(sorted(sys.modules)), file=sys.stderr))
from flexlambda.cli import main
sys.exit(main())
"""


def _modules(code: str, *args: str) -> set[str]:
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return set(json.loads(done.stderr.strip().splitlines()[-1]))


def test_the_fmus_modules_import_no_scipy():
    modules = _modules("import json, sys\n"
                       "import flexlambda.robot.control.controllers, flexlambda.robot.model.plant\n"
                       "import flexlambda.robot.model.friction, flexlambda.robot.model.loads\n"
                       "print(json.dumps(sorted(sys.modules)), file=sys.stderr)")
    assert not {m for m in modules if m.split(".")[0] == "scipy"}


def test_a_run_with_the_shipped_feedforward_imports_neither_scipy_integrate_nor_optimize(robot_build, tmp_path):
    modules = _modules(MODULES_AT_EXIT, "run", "--ssp", str(robot_build / "LambdaRobot.ssp"),
                       "--scenario", "combined", "--controller", "nlc-dob", "--stop", "0.01",
                       "--out", str(tmp_path / "run"))
    assert (tmp_path / "run" / "result.csv").is_file()
    assert not modules & {"scipy.integrate", "scipy.optimize"}


def test_the_four_fmus_bundle_one_package_with_only_what_they_import(robot_build):
    import zipfile

    packages, sources = set(), set()
    for fmu in sorted(robot_build.glob("*.fmu")):
        with zipfile.ZipFile(fmu) as archive:
            names = [n for n in archive.namelist() if n.startswith("resources/_flexlambda_")]
        packages |= {n.split("/")[1] for n in names}
        sources |= {n.split("/", 2)[2] for n in names if n.endswith(".py")}
    assert len(packages) == 1  # one import in a master's process, one modal reduction for plant and controller
    assert "robot/model/plant.py" in sources and "robot/control/controllers.py" in sources
    assert not {s for s in sources if s.startswith(("cli", "robot/study/", "robot/sweep/", "cosim/master/",
                                                    "cosim/remote/", "cosim/ssp/"))}


def test_the_ssp_stores_its_fmus_as_they_are(robot_build):
    import zipfile

    with zipfile.ZipFile(robot_build / "LambdaRobot.ssp") as archive:
        methods = {info.filename: info.compress_type for info in archive.infolist()}
    assert {m for name, m in methods.items() if name.endswith(".fmu")} == {zipfile.ZIP_STORED}  # no second inflate
    assert methods["SystemStructure.ssd"] == zipfile.ZIP_DEFLATED

"""The project's files and its default system: found in a checkout and in an installed copy,
built once per content of its sources, safely when two processes want it at once."""
import csv
import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.robot import project

ROOT = Path(__file__).resolve().parents[2]
# What a wheel is built from (pyproject.toml, setup.py, MANIFEST.in): nothing else of the checkout.
DISTRIBUTION = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "src", "ssp", "fmus")
BUILDING = "building the project's system"


def _copy_sources(target: Path) -> tuple[Path, Path]:
    shutil.copytree(project.ssp_dir(), target / "ssp")
    shutil.copytree(project.fmus_dir(), target / "fmus", ignore=shutil.ignore_patterns("__pycache__"))
    return target / "ssp", target / "fmus"


def test_the_key_is_the_content_of_the_sources(tmp_path):
    ssp, fmus = _copy_sources(tmp_path)
    assert project.system_key(ssp, fmus) == project.system_key()  # where the files are does not matter
    ssv = ssp / "friction.ssv"
    ssv.write_text(ssv.read_text().replace('name="Fc"', 'name="Fc" ', 1))
    changed = project.system_key(ssp, fmus)
    assert changed != project.system_key()
    (fmus / "Controller.py").write_text((fmus / "Controller.py").read_text() + "\n")
    assert project.system_key(ssp, fmus) not in (changed, project.system_key())


def test_the_default_system_is_built_once(robot_build, capsys):
    first = project.default_system()
    stamp = first.stat().st_mtime_ns
    assert first == robot_build / project.ARCHIVE and first.parent.name == project.system_key()[:20]
    assert project.default_system() == first and first.stat().st_mtime_ns == stamp
    assert BUILDING not in capsys.readouterr().err


def test_a_missing_system_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv(project.SSP_ENV, str(tmp_path))
    with pytest.raises(UserError, match="LambdaRobot.ssd: no such system structure") as info:
        project.default_system()
    assert "\n" not in str(info.value)


def _cache_with_the_feedforwards(folder: Path, fresh_cache: Path) -> Path:
    """An empty cache of built systems, with the session's feedforward tables in it (as a user's cache
    after a change of the FMU sources: the build computes none of them again)."""
    folder.mkdir()
    for table in fresh_cache.glob("feedforward-*.npz"):
        shutil.copy2(table, folder / table.name)
    return folder


@pytest.mark.slow
def test_two_processes_at_once_build_it_once(tmp_path, robot_build, fresh_cache):
    env = {**os.environ, project.CACHE_ENV: str(_cache_with_the_feedforwards(tmp_path / "cache", fresh_cache))}
    code = "from flexlambda.robot.project import default_system; print(default_system())"
    children = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [child.communicate(timeout=600) for child in children]
    assert [child.returncode for child in children] == [0, 0], [err for _, err in outputs]
    paths = {out.strip() for out, _ in outputs}
    assert len(paths) == 1 and Path(paths.pop()).is_file()
    assert sum(BUILDING in err for _, err in outputs) == 1  # the other one waited and took that build
    assert [p.name for p in (tmp_path / "cache" / "systems").iterdir() if not p.name.endswith(".lock")] \
        == [project.system_key()[:20]]  # no half build left behind


# -- an installed copy ----------------------------------------------------------------------

def _distribution_files() -> list[Path]:
    """The files of DISTRIBUTION, without what the checkout adds (byte code, built extensions, egg-info)."""
    def added(path: Path) -> bool:
        return path.suffix == ".so" or any(part == "__pycache__" or part.endswith(".egg-info") for part in path.parts)

    files = []
    for name in DISTRIBUTION:
        root = ROOT / name
        found = sorted(p for p in root.rglob("*") if p.is_file()) if root.is_dir() else [root]
        files += [p for p in found if not added(p.relative_to(ROOT))]
    return files


def _project_wheel(cache) -> Path:
    """The wheel `pip wheel` builds from the distribution's files, kept in pytest's cache under their
    content (and the Python's version): any change of a source builds it again, an unchanged
    checkout does not compile the kernel again for it."""
    files = _distribution_files()
    digest = hashlib.sha256(sys.version.encode())
    for path in files:
        digest.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    wheels = Path(cache.mkdir("flexlambda_wheel"))
    with project.file_lock(wheels / ".lock"):
        done = wheels / digest.hexdigest()[:20]
        if not done.is_dir():
            for old in wheels.iterdir():  # the wheels of older sources, or one cut short
                if old.is_dir():
                    shutil.rmtree(old)
            source = wheels / "source"
            for path in files:
                (source / path.relative_to(ROOT)).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(path, source / path.relative_to(ROOT))
            subprocess.run([sys.executable, "-m", "pip", "-q", "--disable-pip-version-check", "wheel", "--no-deps",
                            "-w", str(wheels / "building"), str(source)], check=True, capture_output=True, timeout=600)
            (wheels / "building").rename(done)
            shutil.rmtree(source)
        return next(done.glob("flexlambda-*.whl"))


def _fresh_venv(folder: Path) -> Path:
    """A venv with the test venv's dependencies (linked, flexlambda left out) and no flexlambda."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True)
    deps = folder / "deps"
    deps.mkdir()
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        if not entry.name.startswith(("flexlambda", "__editable__", "_flexlambda", "__pycache__")) \
                and entry.suffix != ".pth":
            (deps / entry.name).symlink_to(entry)
    site = subprocess.run([folder / "bin" / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    (Path(site) / "test-dependencies.pth").write_text(f"{deps}\n")
    return folder / "bin" / "python"


@pytest.mark.slow
def test_an_installed_copy_runs_from_anywhere(tmp_path, robot_build, fresh_cache, request):
    wheel = _project_wheel(request.config.cache)
    python = _fresh_venv(tmp_path / "venv")
    pip = [sys.executable, "-m", "pip", "-q", "--disable-pip-version-check"]
    subprocess.run([*pip, "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)], check=True,
                   capture_output=True, timeout=600)
    work = tmp_path / "elsewhere"
    work.mkdir()
    cache = _cache_with_the_feedforwards(tmp_path / "cache", fresh_cache)
    env = {"PATH": os.pathsep.join([str(python.parent), "/usr/local/bin", "/usr/bin", "/bin"]), "HOME": str(tmp_path / "home"), project.CACHE_ENV: str(cache),
           "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    flexlambda = str(python.parent / "flexlambda")

    def command(*args):
        done = subprocess.run([flexlambda, *args], cwd=work, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-3000:]
        return done

    where = subprocess.run([python, "-c", "from flexlambda.robot import project; print(project.project_files())"],
                           cwd=work, env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where).name == project.INSTALLED_DATA and Path(where).is_relative_to(tmp_path / "venv")

    first = command("run", "--scenario", "combined", "--controller", "nlc-dob", "--out", "cosim")
    assert BUILDING in first.stderr and str(cache / "systems") in first.stderr  # the cache is named
    summary = json.loads((work / "cosim" / "summary.json").read_text())
    assert Path(summary["ssp"]).parent.parent == cache / "systems"
    again = command("run", "--scenario", "combined", "--controller", "nlc-dob", "--stop", "0.01", "--out", "again")
    assert BUILDING not in again.stderr  # built once
    command("reference", "--scenario", "combined", "--controller", "nlc-dob", "--out", "reference")
    assert sorted(p.name for p in work.iterdir()) == ["again", "cosim", "reference"]  # nothing else written here

    def rows(name):
        with open(work / name / "result.csv") as handle:
            return list(csv.DictReader(handle))

    cosim, reference = rows("cosim"), rows("reference")
    assert len(cosim) == len(reference) == 901
    deviation = max(((float(a["x_ee"]) - float(b["x_ee"])) ** 2 + (float(a["y_ee"]) - float(b["y_ee"])) ** 2) ** 0.5
                    for a, b in zip(cosim, reference))
    assert deviation < 0.05e-3  # the co-simulation of the installed FMUs is the reference's experiment

"""``flexlambda build [--out build]``: the four robot FMUs and the SSP archive of the system.

Each FMU is built from its adapter in fmus/ with the parameter files it
declares bundled in its resources (see cosim/fmu/parameter_variables.py); the
Controller also ships the feedforward tables of the default parameters, so
that loading it computes nothing. Then ssp/LambdaRobot.ssd, the FMUs and every
.ssv in ssp/ are packed into ``OUT/LambdaRobot.ssp`` and the archive is
checked like ``flexlambda validate`` does. For tools that apply one parameter
binding per component or none (libcosim, Ecos, fmu-manipulation-toolbox's
container), ``OUT/tools/LambdaRobot_SCENARIO_CONTROLLER.ssp`` holds each
scenario x controller with every value of a component in its one binding
(cosim/fmu/ssp_single_binding.py), and LambdaRobot_SCENARIO_CONTROLLER.json the
same for fmu-manipulation-toolbox's container (cosim/fmu/container_description.py).
Beside them the native twins (fmus/native/, robot/fmus/native_build.py): FMI 2.0
in ``OUT/native/``, FMI 3.0 in ``OUT/fmi3/``, each folder with its FMUs, its
LambdaRobot.ssp of the same SSD and parameter sets, and its tools/ archives.
Any failure is one line.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ...cosim.errors import UserError
from .. import project
from ..project import SYSTEM_FILE

# component -> (adapter in fmus/, parameter files bundled in its resources)
COMPONENTS = {
    "controller": ("Controller", ("robot.ssv", "sensors.ssv", "controller.ssv", "gains.ssv")),
    "load": ("EndEffectorLoad", ("load.ssv",)),
    "friction": ("LuGreFriction", ("friction.ssv",)),
    "plant": ("LambdaRobot", ("robot.ssv", "sensors.ssv")),
}


def configure(parser) -> None:
    parser.add_argument("--out", default="build", help="output folder for the FMUs and LambdaRobot.ssp "
                                                      "(default: build)")
    parser.add_argument("--fmus", help="folder of the FMU adapters (default: the project's fmus/)")
    parser.add_argument("--ssp", help=f"folder of {SYSTEM_FILE} and the parameter files (default: the project's ssp/)")
    parser.add_argument("--no-native", action="store_true",
                        help="skip OUT/native/ and OUT/fmi3/: the native FMI 2.0 and FMI 3.0 FMUs (need a C compiler)")
    parser.add_argument("--no-tool-archives", action="store_true",
                        help="skip OUT/tools/: one archive per scenario x controller for tools that apply "
                             "one parameter binding per component, or none")


@contextmanager
def _resources_env(folder: Path):
    """Name the staged resources for the adapter's import-time reads (parameter_variables.RESOURCES_ENV)."""
    from ...cosim.fmu.parameter_variables import RESOURCES_ENV

    old = os.environ.get(RESOURCES_ENV)
    os.environ[RESOURCES_ENV] = str(folder)
    try:
        yield
    finally:
        if old is None:
            del os.environ[RESOURCES_ENV]
        else:
            os.environ[RESOURCES_ENV] = old


def _parameter_files(ssp_dir: Path, names) -> list[Path]:
    paths = [ssp_dir / name for name in names]
    missing = [str(path) for path in paths if not path.is_file()]
    if missing:
        raise UserError(f"missing parameter file(s): {', '.join(missing)}")
    return paths


def default_controller_parameters(files) -> tuple[dict, dict]:
    """(robot parameters, all controller parameters) as the Controller FMU holds them by default."""
    from ...cosim.fmu.parameter_variables import declared_parameters

    robot = {item.name: item.start for item in declared_parameters(files[0])}
    merged = {item.name: item.start for path in files for item in declared_parameters(path)}
    return robot, merged


def prefill_feedforward(files, folder: Path) -> list[Path]:
    """Write the feedforward tables the default controller needs into ``folder`` (the FMU's cache).

    The tables come from the user's cache when it has them (control/feedforward.py
    keys them by the robot's parameters, the trajectory and the horizon).
    """
    from ..control.controllers import trajectory_from
    from ..cache import cache_dir
    from ..control.feedforward import cache_key, feedforward
    from ..model.robot import RobotModel

    robot, merged = default_controller_parameters(files)
    model = RobotModel(robot)
    traj = trajectory_from(merged)
    horizon = float(merged["ff_horizon"])
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for kind in ("flexible", "rigid"):  # rigid: the `fl` controller's
        feedforward(model, traj, horizon, kind=kind, cache=True)
        name = f"feedforward-{kind}-{cache_key(kind, model, traj, horizon, 1e-4)}.npz"
        cached = cache_dir() / name
        if cached.is_file():
            shutil.copy2(cached, folder / name)
        else:  # an unwritable user cache: compute into the FMU's folder directly
            feedforward(model, traj, horizon, kind=kind, cache=folder)
        written.append(folder / name)
    return written


def build_component_fmu(adapter: Path, parameter_files, out_dir: Path, extra=(), bundle_with=()) -> Path:
    """Build one FMU with ``parameter_files`` (and the folders ``extra``) in its resources, bundling
    what ``adapter`` and the adapters ``bundle_with`` import (cosim/fmu/builder.py)."""
    from ...cosim.fmu.builder import build_fmu

    if not adapter.is_file():
        raise UserError(f"{adapter}: no such FMU source")
    with tempfile.TemporaryDirectory(prefix="flexlambda_resources_") as tmp:
        staged = Path(tmp)
        for path in parameter_files:
            shutil.copy2(path, staged / path.name)
        with _resources_env(staged):
            return build_fmu(adapter, out_dir, project_files=[*parameter_files, *extra], bundle_with=bundle_with)


TOOLS_DIR = "tools"
CONTAINER_STEP = 1e-3  # [s] the container's communication step: the controller's sample time


def tool_archive(out_dir: str | Path, scenario: str, controller: str) -> Path:
    """Where ``flexlambda build`` puts the one-binding archive of a scenario x controller."""
    return Path(out_dir) / TOOLS_DIR / f"LambdaRobot_{scenario}_{controller}.ssp"


def pack_tool_archives(archive: Path, out_dir: str | Path, scenarios=None, controllers=None) -> list[Path]:
    """One archive per scenario x controller from ``archive``, each component's values in its one
    binding, the parameter set named SCENARIO_CONTROLLER (what Ecos is told at init), and beside it
    the same as an FMU container description (.json, the values as start values). The archives' paths."""
    from ...cosim.fmu.container_description import write_container_description
    from ...cosim.fmu.ssp_single_binding import pack_single_binding_ssp
    from ..control.controllers import KINDS
    from ..study.system import SCENARIOS, controller_param

    written = []
    for scenario in scenarios or SCENARIOS:
        for controller in controllers or KINDS:
            target = tool_archive(out_dir, scenario, controller)
            params = [controller_param(controller)]  # as `flexlambda run --controller` sets it
            written.append(pack_single_binding_ssp(archive, target, scenario=scenario, params=params,
                                                   set_name=f"{scenario}_{controller}"))
            # fmu-manipulation-toolbox's container: `fmucontainer -container tools/X.json -fmu-directory OUT`
            write_container_description(archive, target.with_suffix(".json"), scenario=scenario, params=params,
                                        name=f"{TOOLS_DIR}/{target.stem}.fmu", step=CONTAINER_STEP)
    return written


def _pack_checked(ssd: Path, fmus: dict[str, Path], ssp_dir: Path, archive: Path) -> Path:
    """pack_ssp, then the archive checked like ``flexlambda validate`` does (a finding is a UserError)."""
    from ...cosim.fmu.checks import check_path
    from ...cosim.fmu.ssp_pack import pack_ssp

    archive = pack_ssp(ssd, fmus, sorted(ssp_dir.glob("*.ssv")), archive)
    findings = check_path(archive)
    if findings:
        raise UserError(f"{archive}: {findings[0]}" + (f" (and {len(findings) - 1} more problems)"
                                                       if len(findings) > 1 else ""))
    return archive


def build_flavour(flavour: str, python_fmus: dict[str, Path], out_dir: Path, ssp_dir: Path,
                  tool_archives: bool) -> Path:
    """``out_dir/FLAVOUR/``: the native twins of ``python_fmus`` and their LambdaRobot.ssp; the archive."""
    from .native_build import FLAVOURS, build_native_fmus

    folder = out_dir / flavour
    fmus = build_native_fmus(python_fmus, folder, FLAVOURS[flavour], ssp_dir)
    archive = _pack_checked(ssp_dir / SYSTEM_FILE, fmus, ssp_dir, folder / project.ARCHIVE)
    if tool_archives:
        pack_tool_archives(archive, folder)
    return archive


def build_all(out_dir: str | Path, fmus_dir: str | Path | None = None, ssp_dir: str | Path | None = None,
              tool_archives: bool = False, native: bool = True) -> dict[str, Path]:
    """Build the four FMUs into ``out_dir`` and pack ``out_dir/LambdaRobot.ssp`` (and with
    ``tool_archives`` the archives of ``pack_tool_archives``), with ``native`` also the native
    flavours (``build_flavour``); component (or flavour) -> path.

    ``fmus_dir`` and ``ssp_dir`` default to the project's (project.py).
    """
    from .native_build import FLAVOURS

    out_dir = Path(out_dir)
    fmus_dir = Path(fmus_dir) if fmus_dir is not None else project.fmus_dir()
    ssp_dir = Path(ssp_dir) if ssp_dir is not None else project.ssp_dir()
    ssd = ssp_dir / SYSTEM_FILE
    if not ssd.is_file():
        raise UserError(f"{ssd}: no such system structure")
    out_dir.mkdir(parents=True, exist_ok=True)
    built: dict[str, Path] = {}
    # Each FMU bundles what all four import: one private package for the system, imported once
    # in a master's process, and the plant and the controller share its modal-reduction cache.
    adapters = [fmus_dir / f"{adapter}.py" for adapter, _ in COMPONENTS.values()]
    missing = [str(path) for path in adapters if not path.is_file()]
    if missing:
        raise UserError(f"{missing[0]}: no such FMU source")
    with tempfile.TemporaryDirectory(prefix="flexlambda_build_") as tmp:
        for component, (adapter, names) in COMPONENTS.items():
            files = _parameter_files(ssp_dir, names)
            extra = []
            if adapter == "Controller":
                cache = Path(tmp) / "feedforward"
                prefill_feedforward(files, cache)
                extra.append(cache)
            built[component] = build_component_fmu(fmus_dir / f"{adapter}.py", files, out_dir, extra, adapters)
    archive = _pack_checked(ssd, built, ssp_dir, out_dir / project.ARCHIVE)
    python_fmus = dict(built)
    built["ssp"] = archive
    if tool_archives:
        pack_tool_archives(archive, out_dir)
        built["tools"] = out_dir / TOOLS_DIR
    for flavour in FLAVOURS if native else ():
        built[flavour] = build_flavour(flavour, python_fmus, out_dir, ssp_dir, tool_archives)
    return built


def run(args) -> int:
    built = build_all(args.out, args.fmus, args.ssp, tool_archives=not args.no_tool_archives,
                      native=not args.no_native)
    for name, path in built.items():
        print(f"{name}: {path}")
    return 0

"""The robot's native FMUs: the four blocks in C (fmus/native/) over the same kernel as the Python FMUs.

Each native FMU is the twin of a Python FMU that ``flexlambda build`` has just
built: its variables (names, types, causalities, units, start values) and the
dependencies of its outputs are read from that FMU's modelDescription, so
the contract (interface.py, docs/interfaces.md) is written once. What the C
side cannot compute without Python travels in its resources, written here:
the plant's model vector p (robot/model/robot.py) and its start state, the
controller's blob (the feedforward tables, the Kalman gain: control/blob.py).
The generic part (tables, modelDescription, compiling, zipping) is the
core's native builder (cosim/fmu/native_builder.py).
"""
from __future__ import annotations

from pathlib import Path

from ...cosim.errors import UserError
from ...cosim.fmu.native_builder import NativeFmu, NativeVariable, build_native_fmu

FLAVOURS = {"native": "2.0", "fmi3": "3.0"}  # flavour -> FMI version; the folder under the build


def native_dir() -> Path:
    """fmus/native/: the shells and the blocks."""
    from ..project import fmus_dir

    return fmus_dir() / "native"


def kernel_dir() -> Path:
    """The robot kernel's C sources (robot/model/kernel/)."""
    return Path(__file__).resolve().parents[1] / "model" / "kernel"


def lugre_dir() -> Path:
    from ..project import fmus_dir

    return fmus_dir() / "c" / "LuGreFriction" / "sources"


def twin_variables(python_fmu: Path) -> tuple[list[NativeVariable], dict, dict]:
    """The variables of a built Python FMU, and its outputs' step and initial dependencies."""
    from fmpy import read_model_description

    md = read_model_description(str(python_fmu), validate=False)
    variables = []
    for v in md.modelVariables:
        start = v.start
        if start is not None:
            start = {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1", True),
                     "String": str}[v.type](start)
        variables.append(NativeVariable(v.name, v.type, v.causality, start, v.unit,
                                        v.description, v.variability))
    step = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    initial = {u.variable.name: [d.name for d in u.dependencies] for u in md.initialUnknowns
               if u.variable.causality == "output"}
    return variables, step, initial


def _shell(fmi_version: str) -> list[Path]:
    native = native_dir()
    return [native / ("fmi3_shell.c" if fmi_version == "3.0" else "fmi2_shell.c"), native / "shell_core.c"]


def _common_headers() -> list[Path]:
    native = native_dir()
    return [native / "block.h", native / "shell_core.h"]


def friction_spec(python_fmu: Path, fmi_version: str) -> NativeFmu:
    variables, step, initial = twin_variables(python_fmu)
    return NativeFmu("LuGreFriction", "LuGre friction on both drives; outputs are the step-average force "
                     "on the carts (native, over fmus/c/LuGreFriction/sources/lugre.c)", variables,
                     sources=[*_shell(fmi_version), native_dir() / "block_friction.c", lugre_dir() / "lugre.c"],
                     headers=[*_common_headers(), lugre_dir() / "lugre.h"], output_dependencies=step,
                     initial_dependencies=initial, author="flexlambda")


def _kernel_sources(*names: str) -> list[Path]:
    return [kernel_dir() / name for name in names]


def load_spec(python_fmu: Path, fmi_version: str, ssp_dir: Path) -> NativeFmu:
    variables, step, initial = twin_variables(python_fmu)
    return NativeFmu("EndEffectorLoad", "External EE force of eq. (19)-(20); outputs are its mean over the "
                     "last step (native, over the kernel's loads.c)", variables,
                     sources=[*_shell(fmi_version), native_dir() / "block_load.c", *_kernel_sources("loads.c")],
                     headers=[*_common_headers(), *_kernel_sources("robot_blocks.h")], output_dependencies=step,
                     initial_dependencies=initial, author="flexlambda")


def _numeric_parameters(*paths: Path) -> dict[str, float]:
    from ...cosim.fmu.parameter_variables import declared_parameters

    return {item.name: float(item.start) for path in paths for item in declared_parameters(path)
            if item.type != "String"}


def plant_resources(ssp_dir: Path) -> dict[str, bytes]:
    """plant.blob (p, the start state, the gauges) and plant_built.txt (the values they are for)."""
    from ..control.blob import write_blob
    from ..model.plant import start_state
    from ..model.robot import RobotModel
    from ..model.sensors import SensorParameters
    from ...cosim.fmu.parameter_variables import declared_parameters

    files = [ssp_dir / "robot.ssv", ssp_dir / "sensors.ssv"]
    params = {item.name: item.start for path in files for item in declared_parameters(path)}
    model = RobotModel(params)
    x0 = start_state(model, params)
    gauges = SensorParameters.from_mapping(params).gauges(model)
    blob = write_blob({"model_p": model.p, "x0": x0, "gauges": gauges})
    built = "".join(f"{name} {value!r}\n" for name, value in _numeric_parameters(*files).items())
    return {"plant.blob": blob, "plant_built.txt": built.encode()}


def _check_in_order(variables: list[NativeVariable], expected: list[tuple[str, str]], what: str) -> None:
    """The blocks read their ports as one run of values from s1 on, in the order of interface.py."""
    names = [v.name for v in variables]
    start = names.index("s1") if "s1" in names else -1
    if start < 0 or names[start:start + len(expected)] != [name for name, _ in expected]:
        raise UserError(f"native {what}: the Python FMU's do not follow interface.py's order")


def _check_plant_outputs(variables: list[NativeVariable], n_modes: int) -> None:
    from .interface import plant_outputs

    _check_in_order(variables, plant_outputs(n_modes), "LambdaRobot's outputs")


def plant_spec(python_fmu: Path, fmi_version: str, ssp_dir: Path) -> NativeFmu:
    variables, step, initial = twin_variables(python_fmu)
    n_modes = int(next(v.start for v in variables if v.name == "n_modes"))
    _check_plant_outputs(variables, n_modes)
    return NativeFmu("LambdaRobot", "Flexible parallel lambda robot (one elastic long link), inputs held over a "
                     "step (native, over the robot kernel)", variables,
                     sources=[*_shell(fmi_version), native_dir() / "block_plant.c",
                              *_kernel_sources("robot_kernel.c", "blob.c", "sensors.c")],
                     headers=[*_common_headers(), *_kernel_sources("robot_blocks.h", "matvec.h")],
                     resources=plant_resources(ssp_dir), output_dependencies=step, initial_dependencies=initial,
                     author="flexlambda")


def controller_resources(ssp_dir: Path) -> dict[str, bytes]:
    """controller-KIND.blob for every kind (each serves both measurements), for the parameter files'
    values, and controller_built.txt (the values they are for)."""
    from ..control.controllers import controller_blobs
    from ..model.robot import RobotModel
    from ...cosim.fmu.parameter_variables import declared_parameters
    from .build_command import COMPONENTS

    files = [ssp_dir / name for name in COMPONENTS["controller"][1]]
    params = {item.name: item.start for path in files for item in declared_parameters(path)}
    robot = {item.name: item.start for item in declared_parameters(files[0])}
    model = RobotModel(robot)  # the robot's parameters alone key the feedforward (as in fmus/Controller.py)
    resources = {f"controller-{kind}.blob": blob for kind, blob in controller_blobs(params, model=model).items()}
    built = "".join(f"{name} {value!r}\n" for name, value in _numeric_parameters(*files).items())
    resources["controller_built.txt"] = built.encode()
    return resources


def _check_controller_inputs(variables: list[NativeVariable], n_modes: int) -> None:
    from .interface import controller_inputs

    _check_in_order(variables, controller_inputs(n_modes), "Controller's inputs")


def controller_spec(python_fmu: Path, fmi_version: str, ssp_dir: Path) -> NativeFmu:
    variables, step, initial = twin_variables(python_fmu)
    _check_controller_inputs(variables, int(next(v.start for v in variables if v.name == "n_modes")))
    return NativeFmu("Controller", "Sampled controller (ff, fl, nlc, nlc-dob, nlc-mdob, nlc-kf, lq-kf) on the "
                     "robot's coordinates (native, over the kernel's controller block)", variables,
                     sources=[*_shell(fmi_version), native_dir() / "block_controller.c",
                              *_kernel_sources("robot_kernel.c", "blob.c", "estimator.c", "controller_block.c",
                                               "disturbance_filter.c", "tracking_law.c")],
                     headers=[*_common_headers(), *_kernel_sources("robot_blocks.h", "matvec.h")],
                     resources=controller_resources(ssp_dir), output_dependencies=step,
                     initial_dependencies=initial, author="flexlambda")


def _friction(python_fmu: Path, fmi_version: str, ssp_dir: Path) -> NativeFmu:
    return friction_spec(python_fmu, fmi_version)


SPECS = {"controller": controller_spec, "load": load_spec, "friction": _friction, "plant": plant_spec}


def build_native_fmus(python_fmus: dict[str, Path], out_dir: str | Path, fmi_version: str,
                      ssp_dir: Path) -> dict[str, Path]:
    """The native twin of each Python FMU in ``python_fmus`` (component -> FMU), in ``out_dir``; a component
    without a twin keeps its Python FMU (copied there), so that the folder holds a whole system."""
    import shutil

    built = {}
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    for component, python_fmu in python_fmus.items():
        if component in SPECS:
            spec = SPECS[component](python_fmu, fmi_version, Path(ssp_dir))
            built[component] = build_native_fmu(spec, out_dir, fmi_version)
        else:
            built[component] = Path(shutil.copy2(python_fmu, Path(out_dir) / Path(python_fmu).name))
    return built

"""Native FMUs: C sources and a variable table compiled into an FMI 2.0 or FMI 3.0 co-simulation FMU.

Nothing here knows a model. A ``NativeFmu`` names the C sources (a shell of
fmus/native/ over a block and what the block calls), the variables (name,
type, causality, start, unit), the dependencies of the outputs and the files
the FMU carries in its resources. ``build_native_fmu`` writes

- ``modelDescription.xml`` for FMI 2.0 or 3.0 from the table (FMI 3.0 adds
  the independent variable ``time`` after the table's variables, so that
  every other value reference is the same in both),
- ``sources/``: the C files, the generated variable table
  (``block_variables.h``/``.c``: a VR_<name> constant per variable, its type,
  causality and start value, which the shells and the block read) and
  ``buildDescription.xml``: a source FMU, which a tool on another platform
  compiles with its FMI headers;
- ``binaries/PLATFORM/ID.so``, compiled here with the system C compiler and
  linked against libc and libm only (``-lm`` explicitly: the mathematics of
  the kernel needs it, and a host that has not loaded libm would fail);
  the modelDescription declares no other platform;

and zips them. Any failure is one line (UserError).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from lxml import etree

from ..errors import UserError
from .archive import zip_folder
from .model_description import unit_definitions

TYPES = ("Real", "Integer", "Boolean", "String")
CAUSALITIES = ("parameter", "input", "output", "local")
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
# As the robot kernel is compiled (setup.py): the same flags give the same rounding.
CFLAGS = ("-std=c99", "-O3", "-fno-math-errno", "-fPIC", "-fvisibility=hidden", "-Wall")
TIME = "time"  # FMI 3.0's independent variable


@dataclass(frozen=True)
class NativeVariable:
    name: str
    type: str  # Real, Integer, Boolean, String
    causality: str  # parameter, input, output, local
    start: Any = None  # parameters and inputs: the start value
    unit: str | None = None
    description: str | None = None
    variability: str | None = None  # default: fixed for parameters, else continuous (discrete if not Real)


@dataclass(frozen=True)
class NativeFmu:
    model_identifier: str
    description: str
    variables: Sequence[NativeVariable]
    sources: Sequence[Path]  # the C files compiled into the binary
    headers: Sequence[Path] = ()  # the files they include (shipped beside them in sources/)
    resources: Mapping[str, Path | bytes] = field(default_factory=dict)  # name in resources/ -> file or content
    output_dependencies: Mapping[str, Sequence[str]] = field(default_factory=dict)  # step mode: output -> inputs
    initial_dependencies: Mapping[str, Sequence[str]] = field(default_factory=dict)  # initialization mode
    author: str = ""
    generation_tool: str = "flexlambda native builder"


def _variability(v: NativeVariable) -> str:
    if v.variability:
        return v.variability
    if v.causality == "parameter":
        return "fixed"
    return "continuous" if v.type == "Real" else "discrete"


def _text(value, kind: str) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Real":
        return repr(float(value))
    if kind == "Integer":
        return str(int(value))
    return str(value)


def _check(spec: NativeFmu) -> None:
    names = [v.name for v in spec.variables]
    if len(set(names)) != len(names):
        raise UserError(f"{spec.model_identifier}: a variable name appears twice")
    for v in spec.variables:
        if v.type not in TYPES or v.causality not in CAUSALITIES:
            raise UserError(f"{spec.model_identifier}: variable {v.name!r}: type {v.type!r} or causality "
                            f"{v.causality!r} is not one of {TYPES} / {CAUSALITIES}")
        if not v.name.isidentifier() or v.name == TIME:
            raise UserError(f"{spec.model_identifier}: variable {v.name!r}: the C table needs an identifier "
                            f"other than {TIME!r}")
        if v.causality in ("parameter", "input") and v.start is None:
            raise UserError(f"{spec.model_identifier}: {v.causality} {v.name!r} needs a start value")
    for table in (spec.output_dependencies, spec.initial_dependencies):
        for output, inputs in table.items():
            unknown = [name for name in (output, *inputs) if name not in names]
            if unknown:
                raise UserError(f"{spec.model_identifier}: dependencies name {unknown[0]!r}, not a variable")


# ---- the variable table in C ------------------------------------------------------------------

def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def variable_table(spec: NativeFmu, guid: str, fmi3: bool) -> tuple[str, str]:
    """(block_variables.h, block_variables.c) for the shells and the block."""
    variables = list(spec.variables)
    slots, rows, enum = {}, [], []
    for vr, v in enumerate(variables):
        slot = slots.setdefault(v.name, len(slots)) if v.type == "String" else -1
        start = v.start if v.start is not None else 0
        number = "0.0" if v.type == "String" else repr(float(start))
        text = _c_string(str(start)) if v.type == "String" else "0"
        rows.append(f"    {{{_c_string(v.name)}, BLOCK_{v.type.upper()}, BLOCK_{v.causality.upper()}, "
                    f"{number}, {text}, {slot}}},")
        enum.append(f"    VR_{v.name} = {vr},")
    if fmi3:  # the independent variable, read as the instance's time
        rows.append(f"    {{{_c_string(TIME)}, BLOCK_REAL, BLOCK_INDEPENDENT, 0.0, 0, -1}},")
        enum.append(f"    VR_{TIME} = {len(variables)},")
    header = "\n".join([
        "/* Generated by flexlambda's native builder from the FMU's variable table: do not edit. */",
        "#ifndef BLOCK_VARIABLES_H", "#define BLOCK_VARIABLES_H", "", '#include "block.h"', "",
        f"#define BLOCK_MODEL_IDENTIFIER {_c_string(spec.model_identifier)}",
        f"#define BLOCK_GUID {_c_string(guid)}",
        f"#define BLOCK_NVARIABLES {len(rows)}",
        f"#define BLOCK_NTEXTS {len(slots)}", "",
        "enum {", *enum, "};", "",
        "extern const BlockVariable block_variables[BLOCK_NVARIABLES];", "", "#endif", ""])
    source = "\n".join([
        "/* Generated by flexlambda's native builder from the FMU's variable table: do not edit. */",
        '#include "block_variables.h"', "",
        "const BlockVariable block_variables[BLOCK_NVARIABLES] = {", *rows, "};", ""])
    return header, source


# ---- modelDescription.xml -------------------------------------------------------------------

def _dependencies(names: Sequence[str], key: Mapping[str, int]) -> str:
    return " ".join(str(i) for i in sorted({key[name] for name in names}))


def _structure(spec: NativeFmu, root, fmi3: bool) -> None:
    structure = etree.SubElement(root, "ModelStructure")
    index = {v.name: (vr if fmi3 else vr + 1) for vr, v in enumerate(spec.variables)}  # FMI 2.0: 1-based indices
    outputs = [v.name for v in spec.variables if v.causality == "output"]

    def unknown(parent, tag: str, name: str, depends) -> None:
        attributes = {"valueReference" if fmi3 else "index": str(index[name])}
        if depends is not None:
            attributes["dependencies"] = _dependencies(depends, index)
        etree.SubElement(parent, tag, attributes)

    outputs_parent = structure if fmi3 else etree.SubElement(structure, "Outputs")
    for name in outputs:
        unknown(outputs_parent, "Output" if fmi3 else "Unknown", name, spec.output_dependencies.get(name))
    initial_parent = structure if fmi3 else etree.SubElement(structure, "InitialUnknowns")
    for name in outputs:
        depends = spec.initial_dependencies.get(name, spec.output_dependencies.get(name))
        unknown(initial_parent, "InitialUnknown" if fmi3 else "Unknown", name, depends)


def _variable_attributes(vr: int, v: NativeVariable) -> dict[str, str]:
    attributes = {"name": v.name, "valueReference": str(vr), "causality": v.causality,
                  "variability": _variability(v)}
    if v.description:
        attributes["description"] = v.description
    return attributes


def model_description(spec: NativeFmu, guid: str, fmi3: bool, source_files: Sequence[str]) -> bytes:
    """The modelDescription.xml of ``spec`` (FMI 3.0 if ``fmi3``, else 2.0)."""
    attributes = {"fmiVersion": "3.0" if fmi3 else "2.0", "modelName": spec.model_identifier,
                  ("instantiationToken" if fmi3 else "guid"): guid, "description": spec.description,
                  "generationTool": spec.generation_tool, "variableNamingConvention": "flat"}
    if spec.author:
        attributes["author"] = spec.author
    if not fmi3:
        attributes["numberOfEventIndicators"] = "0"
    root = etree.Element("fmiModelDescription", attributes)
    cosim = {"modelIdentifier": spec.model_identifier, "canHandleVariableCommunicationStepSize": "true",
             "maxOutputDerivativeOrder": "0"}
    if fmi3:
        cosim.update(canGetAndSetFMUState="true", canSerializeFMUState="true", hasEventMode="false",
                     providesIntermediateUpdate="false")
    else:
        cosim.update(canInterpolateInputs="false", canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                     canNotUseMemoryManagementFunctions="true")
    element = etree.SubElement(root, "CoSimulation", cosim)
    if not fmi3:  # FMI 3.0 names its sources in sources/buildDescription.xml only
        files = etree.SubElement(element, "SourceFiles")
        for name in source_files:
            etree.SubElement(files, "File", name=name)
    units = {v.unit for v in spec.variables if v.type == "Real" and v.unit}
    if units:
        root.append(unit_definitions(units))
    categories = etree.SubElement(root, "LogCategories")
    etree.SubElement(categories, "Category", name="logStatusError", description="errors, always reported")
    etree.SubElement(categories, "Category", name="logAll", description="every other message")
    variables = etree.SubElement(root, "ModelVariables")
    for vr, v in enumerate(spec.variables):
        attributes = _variable_attributes(vr, v)
        start = None if v.causality in ("output", "local") else v.start
        if fmi3:
            element = etree.SubElement(variables, FMI3_TYPES[v.type], attributes)
            if v.type == "Real" and v.unit:
                element.set("unit", v.unit)
            if start is not None:
                if v.type == "String":
                    etree.SubElement(element, "Start", value=str(start))
                else:
                    element.set("start", _text(start, v.type))
        else:
            scalar = etree.SubElement(variables, "ScalarVariable", attributes)
            typed = etree.SubElement(scalar, v.type)
            if start is not None:
                typed.set("start", _text(start, v.type))
            if v.type == "Real" and v.unit:
                typed.set("unit", v.unit)
    if fmi3:
        etree.SubElement(variables, "Float64", name=TIME, valueReference=str(len(spec.variables)),
                         causality="independent", variability="continuous", description="simulation time")
    _structure(spec, root, fmi3)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def build_description(spec: NativeFmu, source_files: Sequence[str]) -> bytes:
    """sources/buildDescription.xml (FMI 3.0's format, which FMI 2.0.4 adopts)."""
    root = etree.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = etree.SubElement(root, "BuildConfiguration", modelIdentifier=spec.model_identifier,
                                     description="C99 shared library; the FMI headers come from the tool")
    files = etree.SubElement(configuration, "SourceFileSet", language="C99")
    for name in source_files:
        etree.SubElement(files, "SourceFile", name=name)
    etree.SubElement(configuration, "Library", name="m", description="libm, on POSIX systems")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


# ---- compiling and packing ---------------------------------------------------------------------

def fmi_headers(fmi3: bool) -> Path:
    """The folder of the FMI headers the binary is compiled with (fmpy ships both versions)."""
    import fmpy

    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / ("fmi3Functions.h" if fmi3 else "fmi2Functions.h")).is_file():
        raise UserError(f"no FMI {'3' if fmi3 else '2'} headers in {folder}")
    return folder


def platform_folder(fmi3: bool) -> str:
    """binaries/<this> of the platform the compiler here builds for."""
    import fmpy

    return fmpy.platform_tuple if fmi3 else fmpy.platform


def has_compiler() -> bool:
    return bool(os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc"))


def compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise UserError("native FMUs: no C compiler (cc) found; set CC")
    return cc


def _compile(cc: str, sources_dir: Path, names: Sequence[str], headers: Path, binary: Path) -> None:
    binary.parent.mkdir(parents=True)
    command = [cc, *CFLAGS, "-shared", "-I", str(sources_dir), "-I", str(headers),
               *[str(sources_dir / name) for name in names], "-o", str(binary),
               "-Wl,--no-undefined", "-lm"]  # libm last, where the linker still needs it
    if sys.platform == "darwin":
        command.remove("-Wl,--no-undefined")
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise UserError(f"native FMU {binary.stem}: the compiler did not run: {exc}") from None
    if result.returncode != 0:
        lines = [line for line in result.stderr.splitlines() if "error" in line] or result.stderr.splitlines()
        raise UserError(f"native FMU {binary.stem}: compilation failed: {' | '.join(lines[:5])}")


def _guid(spec: NativeFmu, fmi3: bool, files: Mapping[str, bytes]) -> str:
    """Deterministic: the same table and sources give the same GUID (and the same FMU)."""
    digest = hashlib.sha256(f"{spec.model_identifier} {fmi3}\n".encode())
    for v in spec.variables:
        digest.update(repr(v).encode())
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name] + b"\0")
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def build_native_fmu(spec: NativeFmu, out_dir: str | Path, fmi_version: str = "2.0") -> Path:
    """``out_dir/MODEL_IDENTIFIER.fmu``: the source FMU of ``spec`` with a binary for this platform."""
    if fmi_version not in ("2.0", "3.0"):
        raise UserError(f"native FMUs: FMI version {fmi_version!r} is not 2.0 or 3.0")
    fmi3 = fmi_version == "3.0"
    _check(spec)
    copied: dict[str, bytes] = {}
    for path in [*spec.sources, *spec.headers]:
        path = Path(path)
        if not path.is_file():
            raise UserError(f"native FMU {spec.model_identifier}: no such source {path}")
        if path.name in copied:
            raise UserError(f"native FMU {spec.model_identifier}: two sources named {path.name}")
        copied[path.name] = path.read_bytes()
    resources = {name: (item if isinstance(item, bytes) else Path(item).read_bytes())
                 for name, item in spec.resources.items()}
    guid = _guid(spec, fmi3, {**copied, **{f"resources/{k}": v for k, v in resources.items()}})
    header, table = variable_table(spec, guid, fmi3)
    source_names = [Path(p).name for p in spec.sources] + ["block_variables.c"]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{spec.model_identifier}.fmu"
    with tempfile.TemporaryDirectory(prefix=".native-", dir=out_dir) as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        sources.mkdir(parents=True)
        for name, content in copied.items():
            (sources / name).write_bytes(content)
        (sources / "block_variables.h").write_text(header)
        (sources / "block_variables.c").write_text(table)
        (sources / "buildDescription.xml").write_bytes(build_description(spec, source_names))
        (root / "modelDescription.xml").write_bytes(model_description(spec, guid, fmi3, source_names))
        if resources:
            (root / "resources").mkdir()
            for name, content in resources.items():
                (root / "resources" / name).write_bytes(content)
        binary = root / "binaries" / platform_folder(fmi3) / f"{spec.model_identifier}.so"
        _compile(compiler(), sources, source_names, fmi_headers(fmi3), binary)
        archive = zip_folder(root, Path(tmp) / fmu.name)
        os.replace(archive, fmu)  # atomic: a reader never sees half an FMU
    return fmu

"""Pack an SSD, its FMUs and its parameter sets into one .ssp archive.

The archive holds ``SystemStructure.ssd`` at its top level and the files under
``resources/``; the SSD's component sources and parameter-binding sources are
rewritten to point there, which is what SSP tools (libcosim among them) expect.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Iterable, Mapping

from lxml import etree

from ..errors import UserError

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"


def pack_ssp(ssd_path: str | Path, fmus: Mapping[str, str | Path], ssv_files: Iterable[str | Path],
             out_path: str | Path) -> Path:
    """Write ``out_path`` (.ssp) from ``ssd_path``; ``fmus`` maps component name -> FMU file."""
    ssd_path, out_path = Path(ssd_path), Path(out_path)
    try:
        tree = etree.parse(str(ssd_path))
    except (OSError, etree.XMLSyntaxError) as exc:
        raise UserError(f"{ssd_path}: cannot read the system structure: {exc}") from None
    fmus = {name: Path(path) for name, path in fmus.items()}
    ssv_files = [Path(path) for path in ssv_files]
    for path in [*fmus.values(), *ssv_files]:
        if not path.is_file():
            raise UserError(f"{path}: no such file to pack")
    if len({p.name for p in fmus.values()}) != len(set(fmus.values())):
        raise UserError("two different FMUs with the same file name cannot share resources/")
    ssv_by_name = {path.name: path for path in ssv_files}

    components = {c.get("name"): c for c in tree.iter(f"{{{SSD_NS}}}Component")}
    unknown = sorted(set(fmus) - set(components))
    if unknown:
        raise UserError(f"{ssd_path}: no component named {', '.join(map(repr, unknown))}")
    without = sorted(set(components) - set(fmus))
    if without:
        raise UserError(f"{ssd_path}: no FMU given for the component(s) {', '.join(map(repr, without))}")
    for name, component in components.items():
        component.set("source", f"resources/{fmus[name].name}")
    for binding in tree.iter(f"{{{SSD_NS}}}ParameterBinding"):
        source = binding.get("source")
        if source is None:
            continue
        filename = Path(source.replace("\\", "/")).name
        if filename not in ssv_by_name:
            raise UserError(f"{ssd_path}: line {binding.sourceline}: parameter binding source {source!r} "
                            f"is not among the parameter sets to pack")
        binding.set("source", f"resources/{filename}")

    out_path.parent.mkdir(parents=True, exist_ok=True)
    partial = out_path.with_suffix(out_path.suffix + ".partial")
    with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd",
                         etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True))
        # An FMU is a compressed archive already: stored as it is, it costs 2 % more space and
        # unpacks as a plain copy (the .ssp of the robot: 35 -> 10-19 ms), not a second inflate.
        for path in sorted(set(fmus.values())):
            archive.write(path, f"resources/{path.name}", compress_type=zipfile.ZIP_STORED)
        for name, path in sorted(ssv_by_name.items()):
            archive.write(path, f"resources/{name}")
    partial.replace(out_path)
    return out_path

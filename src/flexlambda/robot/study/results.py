"""Writing a run's result.csv and summary.json."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...cosim.errors import UserError


def write_results(out: Path, columns: dict, summary: dict) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        names = list(columns)
        data = np.column_stack([np.asarray(columns[n], float) for n in names])
        np.savetxt(out / "result.csv", data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    except OSError as exc:
        raise UserError(f"cannot write results to {out}: {exc}") from None

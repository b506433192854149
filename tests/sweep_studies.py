"""Small studies of fig10-formation for the sweep's tests (unit and integration)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
FIG10 = MISSIONS / "fig10-formation.json"


def write_study(folder: Path, **fields: Any) -> Path:
    """A study file in `folder` (base: fig10 by path), with `fields` over the defaults."""
    study: dict[str, Any] = {
        "name": "small",
        "base": str(FIG10),
        "seeds": 2,
        "axes": {"fleet.count": [9, 16]},
        "metrics": ["survivors", "transient_s"],
        "duration": 6.0,
    }
    study.update(fields)
    path = folder / "study.json"
    path.write_text(json.dumps(study))
    return path

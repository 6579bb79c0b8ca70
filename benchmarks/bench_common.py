"""What the benchmark scripts share."""

from __future__ import annotations

import json
import os


def write_json(path: str | None, results) -> None:
    """Write ``results`` to ``path`` (folders made as needed) and say so; nothing if None."""
    if not path:
        return
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(results, f, indent=1)
    print(f"wrote {path}")

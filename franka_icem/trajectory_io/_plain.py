"""Convert metadata to plain JSON/YAML-safe Python values."""

from __future__ import annotations

import json
from typing import Any

__all__ = ["plain"]


def plain(obj: Any) -> Any:
    """``obj`` with numpy values and arrays turned into lists and numbers, unknowns into str."""

    def default(x: Any) -> Any:
        if hasattr(x, "tolist"):
            return x.tolist()
        return str(x)

    return json.loads(json.dumps(obj, default=default))

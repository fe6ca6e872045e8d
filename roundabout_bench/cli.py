"""Command-line pieces the benchmark scripts share."""

from __future__ import annotations

import argparse
import json
from typing import Any


def parse_override(text: str) -> tuple[str, Any]:
    """``--override KEY=VALUE`` (or ``--option``): the key and the value, JSON when it parses.

    ``d_min=3`` gives ``("d_min", 3)``, ``noise_model=none`` gives ``("noise_model", "none")``.

    Raises:
        argparse.ArgumentTypeError: no ``=`` or an empty key.
    """
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(raw)
    except json.JSONDecodeError:
        return key, raw

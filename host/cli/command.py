"""What a `hilbridge` command is: a summary in the registry (host.cli.COMMANDS), its arguments and
its run. A command parses, calls the library and prints; what it refuses it raises (host.errors),
and host.cli.main turns that into one line on stderr and the exit status."""

from __future__ import annotations

import argparse
import json
import math


class Command:
    """One `hilbridge` command. `description` is its --help text (default: its summary);
    raw_description keeps that text's line breaks."""

    description: str | None = None
    raw_description = False

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add the command's options and arguments to its parser."""

    def run(self, args: argparse.Namespace) -> int:
        """Do what args ask; 0, or 1 for a result that is a failure without being an error."""
        raise NotImplementedError


def json_text(data) -> str:
    """`data` as strict JSON (RFC 8259), the form `--json` prints: a float that is not finite (a
    rise time the step never reached, an infinite gain margin) is null, which every JSON reader
    takes, where Python's default NaN/Infinity is refused by most; numpy scalars as their value."""
    return json.dumps(_finite(data), allow_nan=False)


def _finite(x):
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):  # numpy scalars and 0-d arrays
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x

"""The project's scripts in tools/ (not a package) imported by name, for the tests that check them."""

import importlib
import sys
from pathlib import Path

TOOLS = Path(__file__).resolve().parents[2] / "tools"


def tool(name: str):
    """The module ``tools/NAME.py`` (tools/ joins the import path, as when a tool runs as a script)."""
    if str(TOOLS) not in sys.path:
        sys.path.insert(0, str(TOOLS))
    return importlib.import_module(name)

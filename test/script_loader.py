"""Load a script that is not part of the package (scripts/, launch/) as a module, by its path."""
from __future__ import annotations

import importlib.util
from pathlib import Path
import sys
from types import ModuleType


def load_script(path: Path, name: str) -> ModuleType:
    """
    Return the module executed from ``path`` under ``name``.

    It is put in sys.modules before it runs: dataclasses (and pickling) look their module up by
    name, so a script defining one fails to load otherwise. A second call loads it afresh.
    """
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f'{path}: not a Python file')
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module

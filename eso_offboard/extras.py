"""Optional dependencies. Flight (``eso-offboard run``, the API, the proxy, the mock) needs only
numpy, pymavlink, mavsdk and pyyaml, which ``pip install eso-offboard`` brings; the rest come
with an extra: ``replay`` (pyulog for PX4 ``.ulg``, tqdm for progress bars), ``plots``
(matplotlib), ``fleet`` (pyarrow, dask.distributed); ``all`` is every one of them.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

EXTRA_OF = {
    "pyulog": "replay",
    "tqdm": "replay",
    "matplotlib": "plots",
    "pyarrow": "fleet",
    "distributed": "fleet",
}


class MissingExtra(ImportError):
    """An optional dependency is not installed; the message names the extra that brings it."""


def hint(module: str, what: str) -> str:
    return f"{what} needs {module}: pip install 'eso-offboard[{EXTRA_OF[module]}]'"


def available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(module: str, what: str) -> ModuleType:
    """Import ``module`` (a key of :data:`EXTRA_OF`) or raise :class:`MissingExtra` saying that
    ``what`` needs it and which extra brings it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtra(hint(module, what)) from exc

"""The optional dependencies (pyproject's extras) and the error a missing one raises.

``phforce[sim]`` brings MuJoCo (the closed-loop plant: ``demo``, ``simulate``, ``tune``,
``estimators``, ``export-plant``, verify's ``discrete`` and ``envelope`` sections) and Rich (the
progress bars and tables; without it they are plain lines, :mod:`phforce.core.console`);
``phforce[plot]`` brings matplotlib (every PNG phforce writes). The derivation, code generation,
compilation, the binding and verify's other sections need neither.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from phforce.core.errors import PhforceError

#: module -> (extra, what it is used for)
EXTRAS = {
    "mujoco": ("sim", "the MuJoCo plant"),
    "matplotlib": ("plot", "plots"),
    "rich": ("sim", "progress bars and tables"),
}


class MissingExtra(PhforceError, ImportError):
    """An optional dependency is not installed; the message names the extra to install. An
    ImportError too, so that code which degrades without a module keeps doing so."""

    def __init__(self, module: str, feature: str, hint: str = "") -> None:
        extra = EXTRAS[module][0]
        self.module = module
        self.extra = extra
        super().__init__(
            f'{feature}: {module} is not installed; pip install "phforce[{extra}]"'
            + (f", {hint}" if hint else "")
        )


def available(module: str) -> bool:
    """Whether ``module`` can be imported (found on the path, or already imported)."""
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


def require(module: str, feature: str, hint: str = "") -> ModuleType:
    """``module`` imported, or MissingExtra naming ``feature`` and the extra that installs it
    (``hint``: what else the user can do, appended to the message)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtra(module, feature, hint) from exc


def require_all(modules: tuple[str, ...], feature: str, hint: str = "") -> None:
    """MissingExtra for the first of ``modules`` that is missing, before a long run starts."""
    for module in modules:
        require(module, feature, hint)


def pyplot(feature: str) -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (MissingExtra without it)."""
    matplotlib = require("matplotlib", feature)
    matplotlib.use("Agg")
    return importlib.import_module("matplotlib.pyplot")

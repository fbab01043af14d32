"""phforce: robot description -> verified, real-time-ready port-Hamiltonian force controller.

Implements the robust energy-shaping force regulator of Navarro-Alarcon et al. (IEEE TCST 2014).

The Python API (each name is imported on first use, so ``import phforce`` stays cheap):

* :func:`load_spec` -- a spec from a TOML file or a shipped robot's name;
* :func:`build` -- derive, emit and compile a spec's controller (a cached build);
* :class:`Controller` -- a compiled controller (``Controller.shipped("ur5")``,
  ``Controller.from_spec(path)``): ``law``, ``step``, ``terms``, ``energy``;
* :func:`simulate` -- one closed-loop MuJoCo run (:func:`simulate_laws`: the standard and the
  robust law side by side); :func:`closed_loop` -- the plant driven by
  your own law, from :func:`target_configuration`; :func:`verify` -- the proof checks
  (options: :class:`VerifyOptions`);
* :func:`get_include`, :func:`runtime_sources` -- the C runtime's headers and sources;
* ``__version__`` -- the installed distribution's version.

The modules behind them are laid out by stage (each subpackage's docstring says what it holds):
``core`` (spec, schema, errors, paths), ``tasks`` (the task kinds), ``reference`` (the NumPy
reference), ``toolchain`` (derive, emit, compile, package), ``binding`` (ctypes), ``sim`` (the
MuJoCo plant), ``check`` (proof checks, verify) and ``apps`` (demo, CLI, studies); ``derive`` and
``codegen`` are the symbolic and code-generation stages.
"""

from __future__ import annotations

import importlib
from typing import Any

#: name -> (module, attribute) of the lazily imported API
_API = {
    "load_spec": ("phforce.api", "load_spec"),
    "build": ("phforce.api", "build"),
    "Controller": ("phforce.api", "Controller"),
    "simulate_laws": ("phforce.api", "simulate_laws"),
    "target_configuration": ("phforce.api", "target_configuration"),
    "closed_loop": ("phforce.api", "closed_loop"),
    "simulate": ("phforce.api", "simulate"),
    "verify": ("phforce.api", "verify"),
    "VerifyOptions": ("phforce.check.verify", "VerifyOptions"),
    "get_include": ("phforce.core.paths", "get_include"),
    "runtime_sources": ("phforce.core.paths", "runtime_sources"),
}
__all__ = [*_API, "__version__"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("phforce")
    except PackageNotFoundError:
        return "0+unknown"


def __getattr__(name: str) -> Any:
    """Import an API name on first use (PEP 562)."""
    if name == "__version__":
        value: object = _version()
    elif name in _API:
        module, attr = _API[name]
        value = getattr(importlib.import_module(module), attr)
    else:
        raise AttributeError(f"module 'phforce' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})

"""The force-rate estimator kinds of Appendix C (eqs 46-48), written once: data only.

For each kind (:class:`EstimatorKind`): its name in ``[servo] fdot_estimator``, the C enum
constant and value of ``phf_estimator_kind`` (runtime/include/phforce.h), the paper's equation,
the spec keys it reads and the NumPy reference class that implements it (in
``phforce.reference.estimators``, written from the equations and independent of the C). Each spec
key (:class:`Param`) carries its field of ``phf_estimator_config``, its default (and the
``PHF_DEFAULT_FDOT_*`` macro that holds the same value in the runtime), its admissible range, its
unit and its documentation text.

Read by the spec loader (the kind check, the keys' defaults and ranges), the spec schema (the
``[servo] fdot_*`` row of docs/spec.md and docs/spec.schema.json), the NumPy reference's kind
dispatch (``phforce.reference.estimators.make_estimator``), the ctypes binding's enum mapping
(``phforce.binding.estimators``), the C emitter (``codegen/emit.py``) and ``phforce simulate``'s
numpy backend (``phforce.sim.simulate.NumpyController``). A name or enum value not in
the table raises :class:`KeyError` (:func:`by_name`, :func:`by_value`); nothing falls through to a
default kind. tests/test_estimator_kinds.py checks the table against the C header and each kind's
NumPy reference against its C implementation.

Adding an estimator kind is an entry in :data:`KINDS` (and a :class:`Param` in :data:`PARAMS`
for each new key), its NumPy class and its C; the checklist is the docstring of
tests/test_estimator_kinds.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Shapes of a key's value: one number, one number per constrained direction (m), or the three
#: cubic-model coefficients per direction (3 m).
SCALAR, PER_DIRECTION, CUBIC = "scalar", "per direction", "3 per direction"


@dataclass(frozen=True)
class Param:
    """One ``[servo] fdot_*`` key: the ``phf_estimator_config`` field it sets and its value.

    A scalar's default is ``default``, its range the interval (low, high), closed at an end where
    ``*_closed``; a vector's default is ``template`` repeated per direction, where ``"k_hat"``
    stands for that direction's ``[monitor] stiffness`` (its entries need only be finite).
    """

    key: str
    field: str
    shape: str
    unit: str
    doc: str
    default: float | None = None
    template: tuple[float | str, ...] = ()
    #: the runtime macro with the same default (``None``: the runtime has no fallback value)
    c_default: str | None = None
    low: float = 0.0
    low_closed: bool = False
    high: float = math.inf
    high_closed: bool = False
    #: said after the interval in an out-of-range message, e.g. "a normalised step"
    range_note: str = ""

    def interval(self) -> str:
        """The admissible range, ``"(0, 1]"`` style (``"> 0"`` for (0, inf))."""
        if self.low == 0.0 and not self.low_closed and self.high == math.inf:
            return "> 0"
        lo = "[" if self.low_closed else "("
        hi = "]" if self.high_closed else ")"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"

    def admits(self, value: float) -> bool:
        """Whether a scalar ``value`` lies in the range (finite)."""
        if not math.isfinite(value):
            return False
        above = value >= self.low if self.low_closed else value > self.low
        below = value <= self.high if self.high_closed else value < self.high
        return above and below

    def default_text(self) -> str:
        """The default as the docs show it."""
        if self.shape == SCALAR:
            return f"{self.default:g}"
        shown = ["`[monitor] stiffness`" if t == "k_hat" else f"{t:g}" for t in self.template]
        return shown[0] if len(shown) == 1 else "[" + ", ".join(shown) + "]"


@dataclass(frozen=True)
class EstimatorKind:
    """One kind of ``phf_estimator_kind``."""

    name: str
    c_enum: str
    value: int
    equation: str
    #: the ``[servo]`` keys the kind reads (entries of :data:`PARAMS`)
    keys: tuple[str, ...]
    #: the class in phforce.reference.estimators that implements it in NumPy
    reference: str
    doc: str
    #: whether it reads r and rdot (from the model: x(q)[:m], (J qdot)[:m]) besides f
    uses_r: bool


#: Every ``[servo] fdot_*`` parameter key, in ``phf_estimator_config``'s field order.
PARAMS: tuple[Param, ...] = (
    Param("fdot_cutoff_hz", "cutoff_hz", SCALAR, "Hz", "the low-pass cutoff", default=80.0),
    Param(
        "fdot_gamma", "gamma", SCALAR, "", "the gain, the paper's Gamma", default=0.2,
        c_default="PHF_DEFAULT_FDOT_GAMMA", high=1.0, high_closed=True,
    ),
    Param(
        "fdot_dr_reg", "dr_reg", SCALAR, "m", "the regularisation of the denominator dr'dr + "
        "dr_reg^2", default=3e-3, c_default="PHF_DEFAULT_FDOT_DR_REG",
    ),
    Param(
        "fdot_stiffness0", "stiffness0", PER_DIRECTION, "N/m", "the initial diagonal of S",
        template=("k_hat",),
    ),
    Param(
        "fdot_k_eta", "k_eta", SCALAR, "", "the normalised step", default=0.05,
        c_default="PHF_DEFAULT_FDOT_K_ETA", high=2.0, range_note="a normalised step",
    ),
    Param(
        "fdot_w_reg", "w_reg", SCALAR, "m", "the regularisation of the denominator \\|W\\|^2 + "
        "w_reg^2", default=3e-3, c_default="PHF_DEFAULT_FDOT_W_REG",
    ),
    Param(
        "fdot_eta0", "eta0", CUBIC, "N/m, N/m^2, N/m^3", "the initial cubic coefficients",
        template=("k_hat", 0.0, 0.0),
    ),
)  # fmt: skip

#: The estimator kinds, in ``phf_estimator_kind`` order; the first is the default.
KINDS: tuple[EstimatorKind, ...] = (
    EstimatorKind(
        "secant", "PHF_EST_SECANT", 0, "eq 46", ("fdot_cutoff_hz",), "SecantEstimator",
        "(f - f_prev) / dt through a first-order low-pass", uses_r=False,
    ),
    EstimatorKind(
        "broyden", "PHF_EST_BROYDEN", 1, "eq 47", ("fdot_gamma", "fdot_dr_reg", "fdot_stiffness0"),
        "BroydenEstimator", "a rank-one update of the stiffness S ~ df/dr, fdot = S rdot",
        uses_r=True,
    ),
    EstimatorKind(
        "gradient", "PHF_EST_GRADIENT", 2, "eq 48", ("fdot_k_eta", "fdot_w_reg", "fdot_eta0"),
        "GradientEstimator", "normalised gradient descent on a cubic model of f(r)",
        uses_r=True,
    ),
)  # fmt: skip

#: ``[servo] fdot_estimator``'s default.
DEFAULT_KIND = KINDS[0].name
#: The kinds' names, in enum order.
NAMES: tuple[str, ...] = tuple(k.name for k in KINDS)

_BY_NAME = {k.name: k for k in KINDS}
_BY_VALUE = {k.value: k for k in KINDS}
_PARAM = {p.key: p for p in PARAMS}


def by_name(name: str) -> EstimatorKind:
    """The kind called ``name``; :class:`KeyError` naming the known kinds otherwise."""
    try:
        return _BY_NAME[name]
    except (KeyError, TypeError):
        raise KeyError(
            f"unknown force-rate estimator {name!r} (known: {', '.join(NAMES)})"
        ) from None


def by_value(value: int) -> EstimatorKind:
    """The kind whose ``phf_estimator_kind`` value is ``value``; :class:`KeyError` otherwise."""
    try:
        return _BY_VALUE[value]
    except (KeyError, TypeError):
        raise KeyError(
            f"unknown phf_estimator_kind {value!r} (known: "
            + ", ".join(f"{k.c_enum} = {k.value}" for k in KINDS)
            + ")"
        ) from None


def param(key: str) -> Param:
    """The parameter of ``[servo] key``."""
    return _PARAM[key]


def default(key: str) -> float:
    """The default of the scalar ``[servo] key``."""
    value = _PARAM[key].default
    if value is None:
        raise KeyError(f"[servo] {key} has no scalar default")
    return value

"""The user-facing programs on top of every other layer.

``cli`` (the ``phforce`` command), ``demo`` (the built-in demo), ``new`` (a spec from a raw URDF),
``tune`` (the servo period and gains search), ``bench`` (the benchmarks' driver) and
``estimators_study`` (the stiffness estimators compared in closed loop).
"""

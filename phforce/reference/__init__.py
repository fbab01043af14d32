"""The independent NumPy/Pinocchio reference: the layer every check compares the C against.

``model`` (M(q), T(x), the task charts, both laws, eqs 7-39, and the target configuration),
``batch`` (the same quantities vectorised over many states), ``estimators`` (the stiffness
estimators in NumPy), ``payload`` (a wrist sensor's payload identified from static poses) and
``workspace`` (the singularity scan of the spec's joint region). It shares no
code with the CasADi path (:mod:`phforce.derive`).
"""

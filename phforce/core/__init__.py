"""The bottom layer: what every stage reads and nothing here imports from above.

The spec loader and its schema (``spec``, ``spec_schema``), the URDF reading and vendoring
(``model_urdf``, ``urdf_vendor``), the self-motion coordinates' spec forms (``self_motion``), the
estimator kinds' table (``estimator_kinds``), the C record layouts (``records``), the error types
(``errors``), where the runtime and the generated C live (``paths``), the optional extras
(``extras``), the console (``console``) and the JSON documents' schema stamp (``schema``).
The task kinds (:mod:`phforce.tasks`) sit beside this layer: the spec reads the registry.
"""

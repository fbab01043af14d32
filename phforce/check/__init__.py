"""The checks of a compiled controller, and ``phforce verify`` that runs them.

``proofcheck`` (the passivity proof's identities and the closed loop on sampled states, one
batched engine for the demo and verify), ``generated`` (the C against the spec and the
reference), ``audit`` (the paper's printed equations), ``discrete`` (the sampled-data study),
``envelope`` (the robustness envelope in MuJoCo), ``verify`` (computes the report) and ``report``
(renders it: summary, JSON, Markdown).
"""

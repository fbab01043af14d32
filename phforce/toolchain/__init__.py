"""The build stages: derive (CasADi), emit (C), compile, package.

``pipeline`` runs the stages for a spec into a cached build folder (the spec saved beside the
generated C, the cross-check against the reference, the build lock); ``cpackage`` writes the
CMake/pkg-config package of a derive folder.
"""

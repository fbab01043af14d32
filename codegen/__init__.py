"""C code generation from the CasADi graph, the manifest, and compilation with the runtime."""

"""Symbolic derivation (CasADi and SymPy): Hamiltonian model, T(x), Q and the control laws."""

"""phforce: robot description -> verified, real-time-ready port-Hamiltonian force controller.

Implements the robust energy-shaping force regulator of Navarro-Alarcon et al. (IEEE TCST 2014).
"""

__version__ = "0.1.0"

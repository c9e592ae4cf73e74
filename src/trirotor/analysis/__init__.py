"""System analysis (paper Sec. 3): equilibria, the stabilizability verdict, controllability,
output structure and zero dynamics."""

from trirotor.analysis.equilibria import Equilibrium, find_equilibrium, find_relative_equilibrium

__all__ = ["Equilibrium", "find_equilibrium", "find_relative_equilibrium"]

"""agvfleet: agent-based simulation and on-line cost-parameter estimation for AGV fleets."""

__version__ = "0.1.0"

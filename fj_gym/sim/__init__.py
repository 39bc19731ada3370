"""Simulation drivers built on the compiled plant: the open loop and the compiled closed loop (`closed_loop`)."""
from .initial import seated_state
from .openloop import Trajectory, simulate_open_loop
from .stepping import StepControl

__all__ = ["Trajectory", "simulate_open_loop", "seated_state", "StepControl"]

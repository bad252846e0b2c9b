"""Drone simulation: fly a task step by step, slipping.

- :class:`SimulatedDrone`: one cell per action, slips by the world's slip model.
- :func:`fly`: plan, then execute (the slippery plan's policy, or re-plans after slips).
- :func:`fly_policy`: fly the policy of a plan already made.
- :func:`save_gif`, :func:`save_flight_html`: animations of a flight.
"""

from __future__ import annotations

from apmdp.sim.animate import flight_frames, save_flight_html, save_gif
from apmdp.sim.drone import Move, SimulatedDrone
from apmdp.sim.flight import Flight, FlightStep, fly, fly_policy

__all__ = [
    "Flight",
    "FlightStep",
    "Move",
    "SimulatedDrone",
    "flight_frames",
    "fly",
    "fly_policy",
    "save_flight_html",
    "save_gif",
]

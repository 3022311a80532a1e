"""Physics presets: how a 30-s evaluation is integrated.

``paper`` is what the paper's code ran (RK4 at 1 ms). ``fast`` is chosen by measurement with
``robofarm bench fidelity``: its ranking of robots must agree with ``paper`` at least as
well as ``paper`` agrees with itself under a 1 mm shift of the start (a 30-s run is chaotic,
so that is the floor any cheaper physics is judged against).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

Integrator = Literal["Euler", "RK4", "implicit", "implicitfast"]
INTEGRATORS: tuple[str, ...] = ("Euler", "RK4", "implicit", "implicitfast")
Cone = Literal["pyramidal", "elliptic"]
# Which boxes of a hinge touch the ground: every one, all but the frame bracket (which sits
# between the parent and the servo and is thinner than both), or only the end plate.
HingeContacts = Literal["all", "no_bracket", "end_plate"]
HINGE_CONTACTS: dict[str, frozenset[str]] = {
    "all": frozenset({"frame", "servo1", "servo2"}),
    "no_bracket": frozenset({"servo1", "servo2"}),
    "end_plate": frozenset({"servo2"}),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class PhysicsPreset:
    name: str
    integrator: Integrator = "RK4"
    timestep: float = 0.001
    duration: float = 30.0
    control_hz: float = 20.0
    cone: Cone = "pyramidal"
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-8
    hinge_contacts: HingeContacts = "all"

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator: must be one of {', '.join(INTEGRATORS)}")
        if not 0.0 < self.timestep <= 0.05:
            raise ValueError(f"timestep: must lie in (0, 0.05] s, got {self.timestep}")
        if self.duration <= 0.0:
            raise ValueError(f"duration: must be > 0 s, got {self.duration}")
        if self.control_hz <= 0.0:
            raise ValueError(f"control_hz: must be > 0, got {self.control_hz}")
        steps = 1.0 / (self.control_hz * self.timestep)
        if abs(steps - round(steps)) > 1e-6:
            raise ValueError(
                f"timestep: the control period 1/{self.control_hz} s must be a whole number of "
                f"steps of {self.timestep} s"
            )
        if self.cone not in ("pyramidal", "elliptic"):
            raise ValueError("cone: must be pyramidal or elliptic")
        if self.hinge_contacts not in HINGE_CONTACTS:
            raise ValueError(f"hinge_contacts: must be one of {', '.join(HINGE_CONTACTS)}")
        if self.iterations < 1 or self.ls_iterations < 1:
            raise ValueError("iterations, ls_iterations: must be at least 1")

    @property
    def steps_per_control(self) -> int:
        return round(1.0 / (self.control_hz * self.timestep))

    @property
    def control_updates(self) -> int:
        return round(self.duration * self.control_hz)

    @property
    def steps(self) -> int:
        return self.steps_per_control * self.control_updates

    def with_duration(self, duration: float) -> PhysicsPreset:
        return replace(self, duration=duration)


PAPER = PhysicsPreset(name="paper", integrator="RK4", timestep=0.001)
# Chosen with `robofarm bench fidelity` (README, "Figures"). On its 100 robots (seed 0) the
# floor rho(paper, paper shifted 1 mm) is 0.750; Euler at 1.25 ms without bracket contacts
# reached 0.793 at 5.5x the speed of paper (5.2x once the native collision filter sped up
# both; over 300 robots 0.798 against a floor of 0.764). Faster candidates fell below the
# floor there: Euler 1.667 ms 0.589 (7.6x), Euler 2 ms 0.551 (8.8x); on other samples of
# 40-60 robots Euler 2 ms scored 0.69-0.81 against floors of 0.48-0.77, a coin flip at best.
FAST = PhysicsPreset(name="fast", integrator="Euler", timestep=0.00125, hinge_contacts="no_bracket")

PRESETS: dict[str, PhysicsPreset] = {"paper": PAPER, "fast": FAST}


def get_preset(name: str) -> PhysicsPreset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"preset: must be one of {', '.join(PRESETS)}, got {name!r}") from None

"""Physics presets: which model a 30-s evaluation simulates, and how it is integrated.

``paper`` is the model the paper's code builds and runs (``docs/fidelity.md``): its masses,
hinge layout, self-collision, control timing, terrain, start and fitness rule, RK4 at 1 ms.
``fast`` is chosen by measurement with ``robofarm bench fidelity``: its ranking of robots
must agree with ``paper`` at least as well as ``paper`` agrees with itself under a 1 mm shift
of the start (a 30-s run is chaotic, so that is the floor any cheaper physics is judged
against).

``paper-v1`` and ``fast-v1`` are robofarm's first model (nominal masses, its own hinge
layout and terrain, no self-collision, control from t = 0, plain displacement). Runs
recorded before the paper's model was reproduced name them in their config, so that they
keep, and ``robofarm recheck`` still reproduces, the physics they ran with.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

TerrainKind = Literal["rough", "flat"]
"""The grounds a trial can run on (built by ``worker.terrain``): the paper's rough corridor
and its flat strip. Named here, not in ``terrain``, so that reading a preset needs no numpy."""
TERRAINS: tuple[str, ...] = ("rough", "flat")

MAX_TRIAL_SECONDS = 600.0
"""The longest trial robofarm simulates, in seconds (20 times the paper's 30 s): a run's
``duration``, ``evaluate``, ``render``, ``view`` and a budget study all keep to it, so that a
typo (``--duration 100000``) cannot start a trial of days."""

Integrator = Literal["Euler", "RK4", "implicit", "implicitfast"]
INTEGRATORS: tuple[str, ...] = ("Euler", "RK4", "implicit", "implicitfast")
Cone = Literal["pyramidal", "elliptic"]
# Which boxes of a hinge touch the ground: every one, all but the frame bracket (which sits
# between the parent and the servo and is thinner than both), or only the end plate.
HingeContacts = Literal["all", "no_bracket", "end_plate"]
ModelKind = Literal["paper", "v1"]
MODELS: tuple[str, ...] = ("paper", "v1")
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
    model: ModelKind = "paper"
    terrain: TerrainKind = "rough"

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"model: must be one of {', '.join(MODELS)}, got {self.model!r}")
        if self.terrain not in TERRAINS:
            raise ValueError(f"terrain: must be one of {', '.join(TERRAINS)}, got {self.terrain!r}")
        if self.model == "v1" and self.terrain != "rough":
            raise ValueError("terrain: the v1 model has only its rough corridor")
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

    def with_terrain(self, terrain: str) -> PhysicsPreset:
        """The preset on another terrain (``rough`` or ``flat``; checked on creation)."""
        if terrain not in TERRAINS:
            raise ValueError(f"terrain: must be one of {', '.join(TERRAINS)}, got {terrain!r}")
        return replace(self, terrain=terrain)  # type: ignore[arg-type]


PAPER = PhysicsPreset(name="paper", integrator="RK4", timestep=0.001)
# Derived again from the paper's model with `robofarm bench fidelity` (docs/benchmarks.md): on
# its 60 robots (seed 0) the floor rho(paper, paper shifted 1 mm) is 0.925 (the paper's model
# is far less chaotic than v1: smoother ground, the start on flat ground); Euler at 1.25 ms
# without bracket contacts reaches 0.937 at 5.2x the speed of paper. Below the floor: Euler
# 1.25 ms with every contact 0.876 (4.8x), Euler 1.667 ms 0.859 (6.7x), implicitfast 1.25 ms
# 0.865 (4.9x), Euler 1 ms 0.724 (4.2x).
FAST = PhysicsPreset(name="fast", integrator="Euler", timestep=0.00125, hinge_contacts="no_bracket")

# robofarm's first model. On its 100 robots (seed 0) the floor rho(paper-v1, shifted 1 mm)
# was 0.750; Euler at 1.25 ms without bracket contacts reached 0.793 at 5.5x the speed
# (over 300 robots 0.798 against a floor of 0.764).
PAPER_V1 = PhysicsPreset(name="paper-v1", integrator="RK4", timestep=0.001, model="v1")
FAST_V1 = PhysicsPreset(
    name="fast-v1", integrator="Euler", timestep=0.00125, hinge_contacts="no_bracket", model="v1"
)

PRESETS: dict[str, PhysicsPreset] = {
    "paper": PAPER,
    "fast": FAST,
    "paper-v1": PAPER_V1,
    "fast-v1": FAST_V1,
}


MEASURED_TRIAL_SECONDS: dict[str, float] = {
    "paper": 2.6499,
    "fast": 0.4779,
    "paper-v1": 2.6499,
    "fast-v1": 0.4779,
}
"""CPU seconds one 30-s trial of a 20-module robot takes under each preset, measured with
``robofarm bench sim`` (docs/benchmarks.md); the v1 presets, never timed apart, are given
their integrator's figure. What a plan of runs is estimated to cost before anything of it
has run here (``experiments.cost``): a figure, not a promise."""


def estimated_trial_seconds(preset: str, duration: float) -> float:
    """CPU seconds of one trial of ``duration`` simulated seconds under ``preset``, from
    ``MEASURED_TRIAL_SECONDS`` (a trial's cost grows with its length)."""
    try:
        measured = MEASURED_TRIAL_SECONDS[preset]
    except KeyError:
        raise ValueError(f"preset: must be one of {', '.join(PRESETS)}, got {preset!r}") from None
    return measured * duration / PAPER.duration


def get_preset(name: str) -> PhysicsPreset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"preset: must be one of {', '.join(PRESETS)}, got {name!r}") from None

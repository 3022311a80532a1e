"""``ApiSettings``: what one server accepts, so that no client can take the farm for itself.

Each has a safe default and an environment variable (read by ``ApiSettings.from_env``,
which ``create_app`` uses when given none): the limits on a new run
(``coordinator.limits.Limits``), the runs one client may queue per minute
(``ROBOFARM_MAX_RUNS_PER_MINUTE``), and the largest request body
(``ROBOFARM_MAX_BODY_BYTES``). They are written into the OpenAPI description, so a client
reads the rules where it reads the schema.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field

from robofarm.coordinator.limits import Limits

ENV_RUNS_PER_MINUTE = "ROBOFARM_MAX_RUNS_PER_MINUTE"
ENV_MAX_BODY_BYTES = "ROBOFARM_MAX_BODY_BYTES"


@dataclass(frozen=True, slots=True, kw_only=True)
class ApiSettings:
    limits: Limits = field(default_factory=Limits)
    runs_per_minute: int = 30
    max_body_bytes: int = 1 << 20

    def __post_init__(self) -> None:
        if not isinstance(self.limits, Limits):
            raise ValueError(f"limits: must be a Limits, got {self.limits!r}")
        for name in ("runs_per_minute", "max_body_bytes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be a whole number >= 1, got {value!r}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> ApiSettings:
        """The settings the environment gives; a bad value is a ``ValueError`` naming it."""
        env = os.environ if environ is None else environ
        values: dict[str, int] = {}
        for var, name in (
            (ENV_RUNS_PER_MINUTE, "runs_per_minute"),
            (ENV_MAX_BODY_BYTES, "max_body_bytes"),
        ):
            text = env.get(var, "").strip()
            if not text:
                continue
            try:
                values[name] = int(text)
            except ValueError:
                raise ValueError(f"{var}={text!r}: must be a whole number") from None
            if values[name] < 1:
                raise ValueError(f"{var}={text!r}: must be >= 1")
        return cls(limits=Limits.from_env(env), **values)

    def describe(self) -> str:
        """The rules in Markdown, for the OpenAPI description."""
        return (
            "**Limits.** A new run: "
            f"{self.limits.describe()}. At most {self.runs_per_minute} runs queued per "
            f"client address per minute (${ENV_RUNS_PER_MINUTE}; 429 with Retry-After "
            f"beyond). Request bodies of at most {self.max_body_bytes:,} bytes "
            f"(${ENV_MAX_BODY_BYTES}; 413 beyond). JSON numbers must be finite, text "
            "valid Unicode without NUL characters, integers JSON integers (not booleans)."
        )

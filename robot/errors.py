"""The one exception type of the genome package.

Users write genomes by hand, so every refusal names the node's path in the tree
(``core.sides.front.rotation``) and the rule it broke: that is what lets them fix the
file without reading our code.
"""

from __future__ import annotations


class GenomeError(ValueError):
    """A genome that breaks a rule of the format or of the body it develops into."""

    def __init__(self, path: str, rule: str) -> None:
        super().__init__(f"{path}: {rule}")
        self.path = path
        self.rule = rule

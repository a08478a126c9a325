"""User-facing errors: one line per problem, naming the field, the YAML line, the value and the rule.

Every command catches :class:`GlasstwinError` at the top and exits with code 2 after printing its
lines, so a bad recipe never produces a traceback.
"""

from __future__ import annotations


class GlasstwinError(Exception):
    """An error caused by the user's input (a recipe, a file, a flag), reported without traceback."""

    def __init__(self, problems: list[str] | str, source: str | None = None) -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        self.source = source
        super().__init__("\n".join(self.lines()))

    def lines(self) -> list[str]:
        prefix = f"{self.source}: " if self.source else ""
        return [prefix + p for p in self.problems]


class RecipeError(GlasstwinError):
    """A recipe that does not describe a valid cell."""

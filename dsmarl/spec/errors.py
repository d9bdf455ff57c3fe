"""SpecError: a bad spec or recipe, described so that a person can fix it without a traceback."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SpecIssue:
    line: int | None
    column: int | None
    field: str
    message: str

    def render(self, source: str) -> str:
        where = source
        if self.line is not None:
            where += f", line {self.line}, column {self.column}"
        field = f", field {self.field}" if self.field else ""
        return f"{where}{field}: {self.message}"


class SpecError(ValueError):
    """Raised for any spec or recipe that cannot be used; `str()` is the message to show."""

    def __init__(self, source: str, issues: list[SpecIssue]) -> None:
        self.source = source
        self.issues = issues
        super().__init__(self.render())

    def render(self) -> str:
        return "\n".join(issue.render(self.source) for issue in self.issues)


def located(field: tuple, message: str) -> Exception:
    """A validation error that points at `field`, a path relative to the model raising it.

    Pydantic places a model validator's error on the model itself; a cross-field check knows
    better which field is wrong, and the YAML loader uses this to report that field's line.
    """
    from pydantic_core import PydanticCustomError

    return PydanticCustomError("located", "{message}", {"message": message, "field": field})

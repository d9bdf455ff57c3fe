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

"""The learners' exceptions."""

from __future__ import annotations


class NonFiniteError(FloatingPointError):
    """A loss, gradient or parameter became NaN or infinite during an update."""


class DeviceError(RuntimeError):
    """The spec asks for a torch device this machine does not have."""

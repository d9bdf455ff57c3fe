"""checkpoints/latest.pt and the one before it, previous.pt: a run survives a corrupt checkpoint.

Each save writes the new checkpoint in full to a temporary file, then moves latest.pt to
previous.pt and the new file to latest.pt; a kill between the two moves leaves previous.pt, which
`load_latest` falls back to.  A checkpoint that cannot be read (truncated, empty, not a
checkpoint) is reported by name, never as a traceback.

Files from elsewhere cannot run code: a checkpoint (and policy.pt) holds only tensors and plain
containers and numbers, and is read with `torch.load(weights_only=True)`. Numpy arrays (the
replay buffer, the environments' state) are stored as tensors marked to come back as arrays; a
file that would unpickle anything else is refused by `read_tensor_file`, naming what it holds.
"""

from __future__ import annotations

import os
import pickle
import warnings
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import torch

from dsmarl.common.files import atomic_write, naming_machine_faults

NUMPY = "__numpy__"  # {NUMPY: tensor}: a numpy array stored as a tensor; NUMPY_SCALAR: a scalar
NUMPY_SCALAR = "__numpy_scalar__"
# A checkpoint written before arrays became tensors pickles numpy arrays; numpy's array
# reconstruction (and nothing else beyond weights_only's own list) is allowed to read it back.
_NUMPY_ARRAY_GLOBALS = [
    np._core.multiarray._reconstruct,
    np.ndarray,
    np.dtype,
    *{type(np.dtype(code)) for code in "?bBhHiIlLqQefdgFDG"},  # numeric dtypes only
]


class CheckpointError(RuntimeError):
    """No checkpoint of the run can be read."""


class UnsafeFileError(ValueError):
    """A checkpoint or policy file would run code (pickled objects beyond tensors) when read."""


def to_tensors(value: Any) -> Any:
    """`value` with every numpy array and scalar replaced by a marked tensor (shares memory)."""
    if isinstance(value, dict):  # dict or OrderedDict (a module's state_dict), kept as it is
        return type(value)((key, to_tensors(item)) for key, item in value.items())
    if isinstance(value, list | tuple):
        return type(value)(to_tensors(item) for item in value)
    if isinstance(value, np.ndarray | np.generic):
        array = np.asarray(value)
        if array.dtype.kind not in "biufc":
            raise TypeError(f"a checkpoint holds numeric arrays only, not dtype {array.dtype}")
        if not (array.flags.c_contiguous and array.flags.writeable):
            array = array.copy(order="C")
        return {NUMPY_SCALAR if isinstance(value, np.generic) else NUMPY: torch.from_numpy(array)}
    return value


def from_tensors(value: Any) -> Any:
    """The inverse of `to_tensors`: marked tensors become numpy arrays (and scalars) again."""
    if isinstance(value, dict):
        if len(value) == 1 and NUMPY in value:
            return value[NUMPY].numpy()
        if len(value) == 1 and NUMPY_SCALAR in value:
            return value[NUMPY_SCALAR].numpy()[()]
        return type(value)((key, from_tensors(item)) for key, item in value.items())
    if isinstance(value, list | tuple):
        return type(value)(from_tensors(item) for item in value)
    return value


def stored_bytes(value: Any) -> int:
    """The tensor bytes `torch.save(value)` writes (its pickled structure adds a few KB)."""
    storages: dict[int, int] = {}

    def visit(item: Any) -> None:
        if isinstance(item, torch.Tensor):
            storage = item.untyped_storage()
            storages[storage.data_ptr()] = storage.nbytes()
        elif isinstance(item, dict):
            for child in item.values():
                visit(child)
        elif isinstance(item, list | tuple):
            for child in item:
                visit(child)

    visit(value)
    return sum(storages.values()) + 64 * 1024


def read_tensor_file(path: Path, what: str) -> Any:
    """torch.load(path, weights_only=True), numpy arrays restored; UnsafeFileError if it needs more.

    Other failures (a truncated or empty file, not a torch file) propagate as torch raises them.
    """
    try:
        with torch.serialization.safe_globals(_NUMPY_ARRAY_GLOBALS):
            # Onto the CPU first, whatever device wrote it: a run trained on a GPU reads on a
            # machine without one, and load_state_dict moves each tensor to its network's device.
            return from_tensors(torch.load(path, weights_only=True, map_location="cpu"))
    except pickle.UnpicklingError:
        try:
            unsafe = torch.serialization.get_unsafe_globals_in_checkpoint(path)
        except Exception:  # the scan reads the file again; damage shows as the load's error
            unsafe = []
        allowed = {f"{g.__module__}.{g.__qualname__}" for g in _NUMPY_ARRAY_GLOBALS}
        unsafe = [name for name in unsafe if name not in allowed]
        if not unsafe:
            raise
        raise UnsafeFileError(
            f"{path} is refused: reading it would unpickle {', '.join(unsafe)}, and a {what} "
            "holds only tensors and numbers (a file that needs more can run code of its own; "
            "it was not loaded)"
        ) from None


class _WriteErrors:
    """The file torch.save writes through, keeping the OSError a write raised: torch's zip
    writer turns it into a RuntimeError about file positions, and a full disk would then read
    as a bug instead of naming the file and the space."""

    def __init__(self, file: BinaryIO) -> None:
        self.file, self.errors = file, []

    def write(self, data) -> int:
        try:
            return self.file.write(data)
        except OSError as error:
            self.errors.append(error)
            raise

    def flush(self) -> None:
        self.file.flush()


def save_tensors(tensors: Any, file: BinaryIO) -> None:
    """torch.save(tensors, file); a failed write raises its own OSError."""
    tracked = _WriteErrors(file)
    try:
        torch.save(tensors, tracked)
    except RuntimeError:
        if tracked.errors:
            raise tracked.errors[0] from None
        raise
    tracked.flush()  # a write buffered in `file` fails here, with its OSError


class Checkpoints:
    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        self.latest = self.directory / "latest.pt"
        self.previous = self.directory / "previous.pt"

    def save(self, state: dict[str, Any]) -> None:
        """Write `state` as latest.pt (the old one becomes previous.pt); it is not changed."""
        tensors = to_tensors(state)
        staged = self.directory / ".next.pt"
        for leftover in self.directory.glob(f"*{staged.name}*"):
            leftover.unlink()  # of a save a second signal (or SIGKILL) ended; only we write here
        atomic_write(
            staged,
            lambda file: save_tensors(tensors, file),
            size=stored_bytes(tensors),
            shown_as=self.latest,
        )
        with naming_machine_faults(self.latest, "move the new checkpoint into place as"):
            if self.latest.exists():
                os.replace(self.latest, self.previous)
            os.replace(staged, self.latest)

    def load_latest(self) -> dict[str, Any] | None:
        """The newest readable checkpoint; None when the run has none yet.

        A checkpoint that would run code is refused outright (UnsafeFileError), never skipped
        for the one before it: the directory has been tampered with and needs a look.
        """
        candidates = [p for p in (self.latest, self.previous) if p.exists()]
        if not candidates:
            return None
        failures = []
        for path in candidates:
            try:
                state = read_tensor_file(path, "training checkpoint")
                if not isinstance(state, dict) or "counters" not in state:
                    raise ValueError("not a dsmarl training checkpoint")
            except UnsafeFileError:
                raise
            except Exception as error:  # torch raises many kinds for a damaged file
                failures.append(f"{path.name}: {type(error).__name__}: {error}".splitlines()[0])
                continue
            if failures:
                warnings.warn(
                    f"{failures[0]}; resuming from {path} instead", RuntimeWarning, stacklevel=2
                )
            return state
        raise CheckpointError(
            f"no checkpoint in {self.directory} can be read ({'; '.join(failures)}); "
            "delete the run directory to start the run again"
        )

    def remove(self) -> None:
        for path in (self.latest, self.previous):
            path.unlink(missing_ok=True)

"""Named internal-state fields of the laws, packed into the flat vector Drake keeps.

A law's internal state (the PC's etâ, the TDE's history) is Drake discrete state, a flat
float vector. Each law names its fields once, in a :class:`StateLayout`: a NamedTuple type
(the record the law reads and writes) and the shape and slot labels of each field, in the
order of the flat vector. The law, the controller system and whatever reads a logged
internal state go through the layout (``layout.unpack(vector).x_prev``,
``log[:, layout.slice("x_prev")]``), never through hard-coded slot numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from rspm_drake.errors import ParameterError
from rspm_drake.model.trajectory import AXIS_NAMES

__all__ = [
    "NoState",
    "StateField",
    "StateLayout",
    "matrix_field",
    "motor_field",
    "scalar_field",
    "task_field",
]


@dataclass(frozen=True)
class StateField:
    """One named field of a law's internal state.

    Attributes
    ----------
    name : str
        The field's name, as in the law's NamedTuple record.
    shape : tuple of int
        () for a scalar, (3,) for a vector, (3, 3) for a matrix (stored by rows).
    labels : tuple of str
        One label per slot of the flat vector (row-major), e.g. "x_prev_phi".
    """

    name: str
    shape: tuple[int, ...]
    labels: tuple[str, ...]

    @property
    def size(self) -> int:
        """Number of slots (1 for a scalar)."""
        return math.prod(self.shape)


def motor_field(name: str) -> StateField:
    """A vector of the three motors (actuator space), slots labelled ``name_1`` .. ``name_3``."""
    return StateField(name, (3,), tuple(f"{name}_{i}" for i in range(1, 4)))


def task_field(name: str) -> StateField:
    """A task-space vector (phi, theta, psi), slots labelled ``name_phi`` .. ``name_psi``."""
    return StateField(name, (3,), tuple(f"{name}_{axis}" for axis in AXIS_NAMES))


def scalar_field(name: str) -> StateField:
    """One scalar slot (e.g. a flag), labelled ``name``."""
    return StateField(name, (), (name,))


def matrix_field(name: str) -> StateField:
    """A (3, 3) matrix stored by rows, slots labelled ``name_11`` .. ``name_33``."""
    labels = tuple(f"{name}_{r}{c}" for r in range(1, 4) for c in range(1, 4))
    return StateField(name, (3, 3), labels)


class NoState(NamedTuple):
    """The record of a law without internal state (CTC, SMC)."""


@dataclass(frozen=True)
class StateLayout:
    """The named fields of a law's internal state and their places in the flat vector.

    Attributes
    ----------
    record : type
        The law's NamedTuple type; its fields, in order, are the state's fields.
    fields : tuple of StateField
        Shape and slot labels of each field, in the same order as ``record``'s fields.
    size : int
        Derived: the length of the flat vector.

    Raises
    ------
    ParameterError
        ``fields`` do not name ``record``'s fields in its order.
    """

    record: type
    fields: tuple[StateField, ...] = ()
    size: int = field(init=False)
    _slices: dict = field(init=False, repr=False, compare=False)
    _places: tuple = field(init=False, repr=False, compare=False)  # (slice, shape) per field

    def __post_init__(self):
        names = tuple(f.name for f in self.fields)
        if names != tuple(self.record._fields):
            raise ParameterError(
                f"state layout names the fields {list(names)}; expected those of "
                f"{self.record.__name__}: {list(self.record._fields)}"
            )
        slices, start = {}, 0
        for f in self.fields:
            slices[f.name] = slice(start, start + f.size)
            start += f.size
        object.__setattr__(self, "size", start)
        object.__setattr__(self, "_slices", slices)
        places = tuple((slices[f.name], f.shape) for f in self.fields)
        object.__setattr__(self, "_places", places)

    @property
    def names(self) -> tuple[str, ...]:
        """The field names, in order."""
        return tuple(f.name for f in self.fields)

    @property
    def labels(self) -> tuple[str, ...]:
        """One label per slot of the flat vector (for logs and plots)."""
        return tuple(label for f in self.fields for label in f.labels)

    def slice(self, name: str) -> slice:
        """The slots of field ``name`` in the flat vector (also for a logged (N, size) array).

        Raises
        ------
        ParameterError
            ``name`` is not a field of this layout.
        """
        try:
            return self._slices[name]
        except KeyError:
            raise ParameterError(
                f"internal-state field {name!r} is not valid; expected one of {list(self.names)}"
            ) from None

    def indices(self, name: str) -> np.ndarray:
        """The slot indices of field ``name`` in the flat vector."""
        return np.arange(self.size)[self.slice(name)]

    def initial(self) -> np.ndarray:
        """The state before the first tick: all zeros."""
        return np.zeros(self.size)

    def unpack(self, vector) -> Any:
        """The record of a flat state vector: each field a view of its slots, reshaped
        (scalars as floats).

        Raises
        ------
        ParameterError
            ``vector`` is not a flat vector of ``size`` slots.
        """
        vector = np.asarray(vector, dtype=float)
        if vector.shape != (self.size,):
            raise ParameterError(
                f"{self.record.__name__} vector has shape {vector.shape}; expected ({self.size},)"
            )
        return self.record._make(
            vector[where.start] if shape == () else vector[where].reshape(shape)
            for where, shape in self._places
        )

    def pack(self, record) -> np.ndarray:
        """The flat vector of a record: each field flattened by rows, in the layout's order.

        Raises
        ------
        ParameterError
            A field has the wrong number of values.
        """
        if not self.fields:
            return np.zeros(0)
        vector = np.concatenate([np.ravel(value) for value in record])
        if vector.size != self.size:  # find the culprit only when there is one
            for f, value in zip(self.fields, record, strict=True):
                if np.size(value) != f.size:
                    raise ParameterError(
                        f"internal-state field {f.name} has {np.size(value)} values; "
                        f"expected {f.size}"
                    )
        return vector

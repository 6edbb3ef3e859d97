"""Strict checks of the fields of a YAML file, written once for every reader of one.

A reader (scenario, campaign, robot limits, robot description) makes one :class:`Checks`
with its exception class, and every check raises that exception with a message that names
the field's path, the bad value and what is expected::

    ideal.yaml: controllers[2] (smc_tde).period_s: 0.0 is out of range; expected > 0
    table_iv_box.yaml: design.kind: 'halton' is not a design; expected one of ['sobol', ...]
    robot.yaml: bodies.proximal.mass_kg = 'abc' is not a number

A field's path (``where``) is built by the caller: the file, then ``: ``, then the keys
joined by ``.`` and list items as ``[i]``. YAML's ``true`` is a bool, and Python's bool is an
int: no number or integer check accepts one.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import NoReturn

__all__ = ["Checks"]


@dataclass(frozen=True)
class Checks:
    """The field checks of one kind of file, each raising ``error`` naming the field.

    Attributes
    ----------
    error : type of ValueError
        Raised by every check (e.g. ``ScenarioError``, ``CampaignError``,
        ``ParameterError``), with the message "<where>: <what is wrong>".
    separator : str
        Between a field and its bad value: ": " gives "seed: 1.5 is not an integer" (scenario
        and campaign files), " = " gives "mass_kg = 'abc' is not a number" (the robot
        description and limits files, in the style of ``errors.positive_number``).
    """

    error: type[ValueError]
    separator: str = ": "

    def fail(self, where: str, message: str) -> NoReturn:
        """Raise ``error`` with "<where>: <message>"."""
        raise self.error(f"{where}: {message}")

    def _refuse(self, where: str, value, problem: str) -> NoReturn:
        raise self.error(f"{where}{self.separator}{value!r} {problem}")

    # -- single values ------------------------------------------------------------------
    def number(
        self,
        value,
        where: str,
        *,
        minimum: float | None = None,
        exclusive: bool = True,
        finite: bool = True,
    ) -> float:
        """``value`` as a float: a YAML number (not a bool), finite, and above ``minimum``.

        Parameters
        ----------
        value : object
            The field's value as parsed.
        where : str
            The field's path, for the message.
        minimum : float, optional
            The lower bound (none without it).
        exclusive : bool
            True: ``value > minimum``; False: ``value >= minimum``.
        finite : bool
            False: let inf and nan through, for a caller whose own check names the range.

        Raises
        ------
        error
            "<where>: 'x' is not a number", "...: inf is not finite" or "...: -1 is out of
            range; expected > 0".
        """
        if isinstance(value, bool) or not isinstance(value, int | float):
            self._refuse(where, value, "is not a number")
        if finite and not math.isfinite(value):
            self._refuse(where, value, "is not finite")
        if minimum is not None and (value <= minimum if exclusive else value < minimum):
            relation = ">" if exclusive else ">="
            self._refuse(where, value, f"is out of range; expected {relation} {minimum:g}")
        return float(value)

    def integer(self, value, where: str, *, minimum: int | None = None) -> int:
        """``value`` as an int: a whole YAML number (3 or 3.0; not 1.5, a bool, inf or nan),
        >= ``minimum``.

        Raises
        ------
        error
            "<where>: 1.5 is not an integer" or "...: -1 is out of range; expected >= 0".
        """
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
            or int(value) != value
        ):
            self._refuse(where, value, "is not an integer")
        if minimum is not None and value < minimum:
            self._refuse(where, value, f"is out of range; expected >= {minimum}")
        return int(value)

    def boolean(self, value, where: str, *, optional: bool = False) -> bool | None:
        """``value`` if it is true or false (or null, when ``optional``).

        Raises
        ------
        error
            "<where>: 'yes' is not true or false" (or "... true, false or null").
        """
        if optional and value is None:
            return None
        if not isinstance(value, bool):
            self._refuse(
                where, value, "is not true, false or null" if optional else "is not true or false"
            )
        return value

    def choice(self, value, choices: Collection, what: str, where: str):
        """``value`` if it is one of ``choices``.

        Parameters
        ----------
        value : object
        choices : collection
            The allowed values (a tuple, or a mapping's keys).
        what : str
            What a value is, for the message: "a plant", "a design".
        where : str

        Raises
        ------
        error
            "<where>: 'simscape' is not a plant; expected one of ['prototype', ...]".
        """
        try:
            known = value in choices
        except TypeError:  # an unhashable value (a list, a mapping) is no key of a mapping
            known = False
        if not known:
            self._refuse(where, value, f"is not {what}; expected one of {list(choices)}")
        return value

    def name(self, value, where: str) -> str:
        """``value`` if it is a name: non-empty text of letters, digits and ``_`` (it names
        folders and runs).

        Raises
        ------
        error
            "<where>: 'a-b' is not a name (letters, digits and _ only)".
        """
        if not isinstance(value, str) or not value or not value.replace("_", "").isalnum():
            self._refuse(where, value, "is not a name (letters, digits and _ only)")
        return value

    def text(self, value, where: str) -> str:
        """``value`` if it is text.

        Raises
        ------
        error
            "<where>: 3 is not text".
        """
        if not isinstance(value, str):
            self._refuse(where, value, "is not text")
        return value

    def path(self, value, where: str) -> str | None:
        """``value`` if it is a file path (text) or null.

        Raises
        ------
        error
            "<where>: 3 is not a file path".
        """
        if value is not None and not isinstance(value, str):
            self._refuse(where, value, "is not a file path")
        return value

    def sequence(self, value, where: str, what: str, *, length: int | None = None) -> list:
        """``value`` if it is a YAML list of ``length`` items (without it: at least one).

        Parameters
        ----------
        value : object
        where : str
        what : str
            What the list must be, for the message: "a range [low, high]".
        length : int, optional
            The exact number of items.

        Raises
        ------
        error
            "<where>: [] is not a non-empty list of values".
        """
        if not isinstance(value, list) or (
            len(value) != length if length is not None else not value
        ):
            self._refuse(where, value, f"is not {what}")
        return value

    # -- mappings -----------------------------------------------------------------------
    def mapping(self, value, where: str, what: str = "a mapping") -> dict:
        """``value`` if it is a YAML mapping.

        Raises
        ------
        error
            "<where>: expected a mapping, got list" (``what`` in place of "a mapping").
        """
        if not isinstance(value, dict):
            self.fail(where, f"expected {what}, got {type(value).__name__}")
        return value

    def keys(
        self,
        data: Mapping,
        allowed: Collection,
        where: str,
        *,
        required: Collection = (),
        joiner: str = ".",
        context: str = "",
    ) -> None:
        """Refuse keys of ``data`` outside ``allowed``, then a missing key of ``required``.

        Parameters
        ----------
        data : mapping
        allowed : collection of str
            Every key ``data`` may have, in the order the message lists them.
        where : str
            The mapping's path.
        required : collection of str
            The keys ``data`` must have, checked in this order.
        joiner : str
            Between ``where`` and a missing key: "." ("plant.kind"), or ": " at the top of a
            file ("ideal.yaml: seed").
        context : str
            Added after the unknown keys: " for the grid design".

        Raises
        ------
        error
            "<where>: unknown key(s) ['sead']; expected only ['name', 'seed', ...]" or
            "<where>.<key>: missing required key".
        """
        unknown = sorted(set(data) - set(allowed), key=str)
        if unknown:
            self.fail(where, f"unknown key(s) {unknown}{context}; expected only {list(allowed)}")
        for key in required:
            if key not in data:
                self.fail(f"{where}{joiner}{key}", "missing required key")

    def section(self, cls: type, data, where: str) -> dict:
        """The mapping of a dataclass section: its keys are the init fields of ``cls``, those
        without a default required; null or absent is the empty mapping.

        Raises
        ------
        error
            Not a mapping, an unknown key or a missing required one (:meth:`keys`).
        """
        data = self.mapping({} if data is None else data, where)
        fields = [f for f in dataclasses.fields(cls) if f.init]
        required = [
            f.name
            for f in fields
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        ]
        self.keys(data, [f.name for f in fields], where, required=required)
        return data

"""Strict checks of the fields of a YAML file, written once for every reader of one.

A reader (scenario, campaign, robot limits, robot description, uncertainty set) makes one
:class:`Checks` with its exception class, and every check raises that exception with a
message that names the field's path, the bad value and what is expected::

    ideal.yaml: controllers[2] (smc_tde).period_s: 0.0 is out of range; expected > 0 s
    table_iv_box.yaml: design.kind: 'halton' is not a design; expected one of ['sobol', ...]
    robot.yaml: bodies.proximal.mass_kg = 'abc' is not a number

A field's path (``where``) is built by the caller: the file, then ``: ``, then the keys
joined by ``.`` and list items as ``[i]`` (a `` (label)`` after an item names it for the
reader and is no key). YAML's ``true`` is a bool, and Python's bool is an int: no number or
integer check accepts one.

Lines. A file read into a :class:`Document` (``rspm_drake.io.read_yaml_document``) knows the
line and column of every key and list item; a reader that checks inside
``with document.located():`` has each refusal end with where its field is written,
"... (line 17, column 5)" (the key's position for a mapping entry, the item's for a list item,
the nearest enclosing one for a missing key). A mapping built in code has no lines, and its
messages none.

Rules. A dataclass whose fields are plain typed values (float, int, bool, str, each maybe
``| None``) declares each field's rule next to it, ``time_step_s: float = rule(5e-4,
unit="s", gt=0.0)``: the annotation gives the type, the rule the unit, the range and the
allowed choices. :meth:`Checks.fields` reads a YAML section of such a dataclass by its rules
(and a reader's own check for the fields without one), :meth:`Checks.field` one field, and
:meth:`Checks.instance` checks a constructed object by the same rules.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import re
import types
import typing
from collections.abc import Callable, Collection, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NoReturn

__all__ = ["RULE", "Checks", "Document", "Rule", "rule"]

RULE = "rspm_drake.schema.rule"  # the key of a field's Rule in its dataclass metadata
_NO_KEY = object()


# -- rules ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rule:
    """What the value of one dataclass field must be, beyond the type its annotation gives.

    Attributes
    ----------
    unit : str
        The value's unit, for messages ("s", "N·m", "°"; "" for a pure number).
    gt, ge, lt, le : float or None
        Bounds of a number: value > gt, >= ge, < lt, <= le (None: no such bound).
    choices : tuple
        The allowed values (a kind, a mode, a case); empty: any value of the type.
    what : str
        What a choice is, for messages: "a plant" ("'simscape' is not a plant").
    text : str
        A str field without choices: "text" (any), "name" (letters, digits and _) or
        "path" (a file path).
    reason : str
        Why the range is what it is, added to a range message: "the Euler angles'
        singularity".
    """

    unit: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple = ()
    what: str = ""
    text: str = "text"
    reason: str = ""

    def holds(self, value: float) -> bool:
        """Whether ``value`` (a finite number) is inside the bounds."""
        return not (
            (self.gt is not None and value <= self.gt)
            or (self.ge is not None and value < self.ge)
            or (self.lt is not None and value >= self.lt)
            or (self.le is not None and value > self.le)
        )

    def bounded(self) -> bool:
        """Whether the rule has a bound."""
        return any(b is not None for b in (self.gt, self.ge, self.lt, self.le))

    def expected(self, name: str) -> str:
        """The bounds as text: "> 0 s", "<= 30°" or "0 < start_fraction <= 1" (``name``, the
        field, between two bounds), and the reason."""
        unit = self.unit if self.unit in ("", "°") else f" {self.unit}"
        low = (">", self.gt) if self.gt is not None else (">=", self.ge)
        high = ("<", self.lt) if self.lt is not None else ("<=", self.le)
        if low[1] is not None and high[1] is not None:
            left = "<" if low[0] == ">" else "<="
            text = f"{low[1]:g} {left} {name} {high[0]} {high[1]:g}{unit}"
        elif low[1] is not None:
            text = f"{low[0]} {low[1]:g}{unit}"
        else:
            text = f"{high[0]} {high[1]:g}{unit}"
        return f"{text} ({self.reason})" if self.reason else text


def rule(
    default=dataclasses.MISSING,
    *,
    default_factory=dataclasses.MISSING,
    unit: str = "",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: Collection = (),
    what: str = "",
    text: str = "text",
    reason: str = "",
):
    """A dataclass field with its :class:`Rule`: ``kind: str = rule("prototype",
    choices=PLANT_KINDS, what="a plant")``.

    Parameters
    ----------
    default, default_factory
        As for ``dataclasses.field`` (neither: a required field).
    unit, gt, ge, lt, le, choices, what, text, reason
        The :class:`Rule`'s attributes.

    Returns
    -------
    dataclasses.Field
        With the rule in its metadata under ``RULE``.
    """
    if text not in ("text", "name", "path"):
        raise ValueError(f"text = {text!r} is not valid; expected 'text', 'name' or 'path'")
    if choices and not what:
        raise ValueError("a rule with choices needs what a choice is (what='a plant')")
    found = Rule(unit, gt, ge, lt, le, tuple(choices), what, text, reason)
    return dataclasses.field(
        default=default, default_factory=default_factory, metadata={RULE: found}
    )


def _unwrap(hint) -> tuple[type, bool]:
    """(the type, whether None is allowed) of an annotation ``T`` or ``T | None``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        kinds = [a for a in args if a is not type(None)]
        if len(kinds) == 1:
            return kinds[0], len(kinds) < len(args)
    return hint, False


@functools.cache
def _declared(cls: type) -> dict[str, tuple[Rule, type, bool]]:
    """Field name -> (rule, type, optional) of every field of ``cls`` declared with a rule."""
    hints = typing.get_type_hints(cls)
    found = {}
    for f in dataclasses.fields(cls):
        if RULE not in f.metadata:
            continue
        kind, optional = _unwrap(hints[f.name])
        if kind not in (bool, int, float, str):
            raise TypeError(
                f"{cls.__name__}.{f.name}: a rule applies to float, int, bool or str (maybe "
                f"| None), not {hints[f.name]!r}; give the field a custom check"
            )
        found[f.name] = (f.metadata[RULE], kind, optional)
    return found


# -- where a value is written -------------------------------------------------------------
_LABEL = re.compile(r" \([^()]*\)")  # " (smc_tde)" after a list item names it; no key
_PART = re.compile(r"\[(\d+)\]|([^.\[\]]+)")


@dataclass(frozen=True)
class Document:
    """A parsed YAML file: its data, its name in messages, and where each value is written.

    Attributes
    ----------
    data : object
        The file's content, as ``yaml.safe_load`` gives it.
    source : str
        The file as messages name it: the start of every field's path.
    positions : mapping
        Path (a tuple of keys and list indices) -> (line, column), both from 1: the key of
        a mapping entry, a list item itself.
    """

    data: object
    source: str
    positions: Mapping[tuple, tuple[int, int]]

    def position(self, where: str, key=_NO_KEY) -> tuple[int, int] | None:
        """(line, column) of the field ``where`` (a path of this file, module docstring),
        or of its ``key``; its nearest enclosing key or item when it is not written (a
        missing key); None for the top of the file or another file's path."""
        if where == self.source:
            path = ()
        elif where.startswith(f"{self.source}: "):
            rest = _LABEL.sub("", where[len(self.source) + 2 :])
            path = tuple(int(i) if i else name for i, name in _PART.findall(rest))
        else:
            return None
        if key is not _NO_KEY:
            path = (*path, key)
        while path and path not in self.positions:
            path = path[:-1]
        return self.positions[path] if path else None

    def annotate(self, error: Exception) -> None:
        """End the message of ``error`` with the line and column of its field, if
        :class:`Checks` raised it for a field of this file (and no other file did first)."""
        where = getattr(error, "where", None)
        if not isinstance(where, str) or getattr(error, "position", None) is not None:
            return
        position = self.position(where, getattr(error, "key", _NO_KEY))
        if position is None or not error.args:
            return
        error.position = position
        line, column = position
        error.args = (f"{error.args[0]} (line {line}, column {column})", *error.args[1:])

    @contextmanager
    def located(self) -> Iterator[object]:
        """Check ``data`` inside: a refusal of one of its fields names the line
        (:meth:`annotate`). Yields ``data``."""
        try:
            yield self.data
        except ValueError as error:
            self.annotate(error)
            raise


# -- the checks ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Checks:
    """The field checks of one kind of file, each raising ``error`` naming the field.

    Every error raised carries the field's path as ``error.where`` (and an unknown key as
    ``error.key``), which :meth:`Document.annotate` turns into a line.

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

    def _raise(self, message: str, where: str, key=_NO_KEY, cause=None) -> NoReturn:
        error = self.error(message)
        error.where = where
        if key is not _NO_KEY:
            error.key = key
        if cause is None:
            raise error
        raise error from cause

    def fail(self, where: str, message: str, *, at: str | None = None, cause=None) -> NoReturn:
        """Raise ``error`` with "<where>: <message>".

        Parameters
        ----------
        where : str
            The field's path, the start of the message.
        message : str
        at : str, optional
            The path whose line the message gets, when it is not ``where`` (a key that is
            wrong, a YAML field behind a check of the built object).
        cause : exception, optional
            Raised ``from`` it.
        """
        self._raise(f"{where}: {message}", at or where, cause=cause)

    def refuse(self, where: str, value, problem: str, *, shown: str | None = None) -> NoReturn:
        """Raise ``error`` with "<where><separator><value!r> <problem>" (``shown`` in place
        of the repr: "13 N·m").

        Parameters
        ----------
        where : str
            The field's path, the start of the message (and the line it gets).
        value : object
            The bad value, shown by its repr.
        problem : str
            What is wrong with it: "is not a number".
        shown : str, optional
            The text shown in place of the repr.
        """
        self._raise(f"{where}{self.separator}{shown or repr(value)} {problem}", where)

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
        bounds = Rule(gt=minimum) if exclusive else Rule(ge=minimum)
        return self._number(value, where, bounds, "", finite)

    def _number(self, value, where: str, bounds: Rule, name: str, finite: bool = True):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            self.refuse(where, value, "is not a number")
        if finite and not math.isfinite(value):
            expected = f"; expected {bounds.expected(name)}" if bounds.bounded() else ""
            self.refuse(where, value, f"is not finite{expected}")
        if not bounds.holds(value):
            self.refuse(where, value, f"is out of range; expected {bounds.expected(name)}")
        return float(value)

    def integer(self, value, where: str, *, minimum: int | None = None) -> int:
        """``value`` as an int: a whole YAML number (3 or 3.0; not 1.5, a bool, inf or nan),
        >= ``minimum``.

        Parameters
        ----------
        value : object
            The field's value as parsed.
        where : str
            The field's path, for the message.
        minimum : int, optional
            The lower bound, inclusive (none without it).

        Raises
        ------
        error
            "<where>: 1.5 is not an integer" or "...: -1 is out of range; expected >= 0".
        """
        return self._integer(value, where, Rule(ge=minimum), "")

    def _integer(self, value, where: str, bounds: Rule, name: str) -> int:
        if (
            isinstance(value, bool)
            or not isinstance(value, numbers.Real)
            or not math.isfinite(value)
            or int(value) != value
        ):
            self.refuse(where, value, "is not an integer")
        if not bounds.holds(value):
            self.refuse(where, value, f"is out of range; expected {bounds.expected(name)}")
        return int(value)

    def boolean(self, value, where: str, *, optional: bool = False) -> bool | None:
        """``value`` if it is true or false (or null, when ``optional``).

        Parameters
        ----------
        value : object
            The field's value as parsed.
        where : str
            The field's path, for the message.
        optional : bool
            Accept null (None is returned).

        Raises
        ------
        error
            "<where>: 'yes' is not true or false" (or "... true, false or null").
        """
        if optional and value is None:
            return None
        if not isinstance(value, bool):
            self.refuse(
                where, value, "is not true, false or null" if optional else "is not true or false"
            )
        return value

    def choice(self, value, choices: Collection, what: str, where: str, *, at: str | None = None):
        """``value`` if it is one of ``choices``.

        Parameters
        ----------
        value : object
        choices : collection
            The allowed values (a tuple, or a mapping's keys).
        what : str
            What a value is, for the message: "a plant", "a design".
        where : str
        at : str, optional
            The path whose line the message gets, when it is not ``where`` (the value is a
            key of the mapping at ``where``: ``f"{where}.{value}"``).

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
            message = f"{where}{self.separator}{value!r} is not {what}; expected one of "
            self._raise(f"{message}{list(choices)}", at or where)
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
            self.refuse(where, value, "is not a name (letters, digits and _ only)")
        return value

    def text(self, value, where: str) -> str:
        """``value`` if it is text.

        Raises
        ------
        error
            "<where>: 3 is not text".
        """
        if not isinstance(value, str):
            self.refuse(where, value, "is not text")
        return value

    def path(self, value, where: str) -> str | None:
        """``value`` if it is a file path (text) or null.

        Raises
        ------
        error
            "<where>: 3 is not a file path".
        """
        if value is not None and not isinstance(value, str):
            self.refuse(where, value, "is not a file path")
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
            self.refuse(where, value, f"is not {what}")
        return value

    # -- mappings -----------------------------------------------------------------------
    def mapping(self, value, where: str, what: str = "a mapping") -> dict:
        """``value`` if it is a YAML mapping.

        Parameters
        ----------
        value : object
            The value as parsed.
        where : str
            Its path, for the message.
        what : str
            What it must be, for the message: "a mapping of factors".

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
            "<where>: unknown key(s) ['sead']; expected only ['name', 'seed', ...]" (at the
            line of the first unknown key in the file) or "<where>.<key>: missing required
            key".
        """
        unknown = [key for key in data if key not in allowed]
        if unknown:
            listed = sorted(unknown, key=str)
            message = f"unknown key(s) {listed}{context}; expected only {list(allowed)}"
            self._raise(f"{where}: {message}", where, key=unknown[0])
        for key in required:
            if key not in data:
                self.fail(f"{where}{joiner}{key}", "missing required key")

    def section(self, cls: type, data, where: str) -> dict:
        """The mapping of a dataclass section: its keys are the init fields of ``cls``, those
        without a default required; null or absent is the empty mapping.

        Parameters
        ----------
        cls : type
            The dataclass the section describes.
        data : object
            The section's value as parsed (None: empty).
        where : str
            The section's path.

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

    # -- dataclasses by their rules -------------------------------------------------------
    def field(self, cls: type, name: str, value, where: str):
        """``value`` checked by the rule of the field ``name`` of ``cls`` (its type from the
        annotation: a float is a number, an int an integer, then the bounds, the choices,
        the kind of text; null where the annotation allows None).

        Parameters
        ----------
        cls : type
            A dataclass declaring its fields' rules (:func:`rule`).
        name : str
            The field, one declared with a rule.
        value : object
            The field's value as parsed.
        where : str
            The field's path, for the message.

        Raises
        ------
        error
            As :meth:`number`, :meth:`integer`, :meth:`boolean`, :meth:`choice`,
            :meth:`name`, :meth:`text` or :meth:`path`, the range named with its unit.
        """
        found, kind, optional = _declared(cls)[name]
        if kind is bool:
            return self.boolean(value, where, optional=optional)
        if optional and value is None:
            return None
        if kind is str and not found.choices:
            check = {"text": self.text, "name": self.name, "path": self.path}[found.text]
            return check(value, where)
        checked = value
        if kind is float:
            checked = self._number(value, where, found, name)
        elif kind is int:
            checked = self._integer(value, where, found, name)
        if found.choices:  # the value as written in the message: "5.0 is not a case"
            self.choice(value, found.choices, found.what, where)
        return checked

    def fields(
        self,
        cls: type,
        data,
        where: str,
        custom: Callable[[str, object, str], object] | None = None,
    ) -> dict:
        """The checked values of a YAML section of the dataclass ``cls``, in file order: its
        keys checked by :meth:`section`, each field with a rule by :meth:`field`, the others
        by ``custom(key, value, where)``.

        Parameters
        ----------
        cls : type
            The dataclass the section describes.
        data : object
            The section's value as parsed (None: empty).
        where : str
            The section's path; a field's is ``<where>.<key>``.
        custom : callable, optional
            ``custom(key, value, where)`` checks and returns the value of a field without a
            rule.

        Returns
        -------
        dict
            The checked value of each key of ``data``, in file order (absent fields left
            out).

        Raises
        ------
        error
            Naming the section or the field.
        TypeError
            A field has neither a rule nor a ``custom`` check (a mistake in ``cls``).
        """
        data = self.section(cls, data, where)
        declared = _declared(cls)
        values = {}
        for key, value in data.items():
            here = f"{where}.{key}"
            if key in declared:
                values[key] = self.field(cls, key, value, here)
            elif custom is not None:
                values[key] = custom(key, value, here)
            else:
                raise TypeError(f"{cls.__name__}.{key} has neither a rule nor a custom check")
        return values

    def instance(self, obj, prefix: str) -> None:
        """Check every field with a rule of the dataclass object ``obj`` (e.g. in its
        ``__post_init__``); a field's path is ``prefix`` then its name.

        Raises
        ------
        error
            As :meth:`field`.
        """
        for name in _declared(type(obj)):
            self.field(type(obj), name, getattr(obj, name), f"{prefix}{name}")

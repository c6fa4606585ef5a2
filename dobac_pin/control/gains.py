"""Each controller's gains: a frozen dataclass whose fields say what they are.

A controller module declares its gains as a subclass of :class:`Gains`, each field made
by :func:`gain`, which records its unit, meaning, the rule its default follows on an arm
(:meth:`Gains.for_arm`), the range a search may explore and the range that is stable.
:func:`gain_specs` returns those records (:class:`GainSpec`) for any gains class, so a
tuner iterates over them without knowing one name; :func:`set_gains` is the one way a
gain is changed by name (Python, TOML tables, ``--gain`` and sweep grids all go through
it), with did-you-mean for a name it does not know (:class:`GainNotFound`).

A field whose value is itself a :class:`Gains` (an RBF layer of DOBAC's) is reached by a
dotted name (``actor_rbf.width``); the parent field's ``nested`` overrides say how that
use of it is searched.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .._validation import as_vector, check_count, check_positive, is_bool
from ..exceptions import ConfigError, GainNotFound

# The checks a field may name (``check=``): each takes (name, value) and returns the
# validated value, or raises ConfigError.


def _choice(choices: tuple[str, ...]) -> Callable[[str, Any], Any]:
    def check(name, value):
        if value not in choices:
            raise ConfigError(name, value, f"must be one of {', '.join(map(repr, choices))}")
        return value

    return check


def _boolean(name, value):
    if not is_bool(value):
        raise ConfigError(name, value, "must be true or false")
    return bool(value)


CHECKS: dict[str, Callable[[str, Any], Any]] = {
    "positive": check_positive,
    "nonnegative": lambda name, value: check_positive(name, value, True),
    "count": check_count,
    "index": lambda name, value: check_count(name, value, minimum=0),
    "vector_positive": lambda name, value: as_vector(name, value, positive=True),
    "vector_nonnegative": lambda name, value: as_vector(
        name, value, positive=True, allow_zero=True
    ),
    "vector": lambda name, value: as_vector(name, value, positive=False),
    "boolean": _boolean,
}


@dataclass(frozen=True)
class GainSpec:
    """What one gain is: its (dotted) name, unit, meaning, the rule of its default, the
    range a search may explore (``low``..``high``, on a log scale if ``log``, integers if
    ``integer``; or one of ``choices``; neither: not searched) and the range that is
    stable (``stable_low``..``stable_high``, ``stable_note`` says why)."""

    name: str
    unit: str
    meaning: str
    rule: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple | None = None
    stable_low: float | None = None
    stable_high: float | None = None
    stable_note: str = ""
    per_joint: bool = False

    @property
    def searchable(self) -> bool:
        """Whether a search explores this gain (a range or a set of choices)."""
        return self.low is not None or self.choices is not None


def gain(
    default: Any = dataclasses.MISSING,
    *,
    default_factory: Any = dataclasses.MISSING,
    unit: str = "-",
    meaning: str,
    rule: str,
    check: str | None = None,
    search: tuple[float, float] | None = None,
    log: bool = False,
    integer: bool = False,
    choices: tuple | None = None,
    stable: tuple[float | None, float | None] = (None, None),
    stable_note: str = "",
    per_joint: bool = False,
    nested: Mapping[str, Mapping[str, Any]] | None = None,
):
    """A gains field and its record (see :class:`GainSpec`). ``check`` names one of
    :data:`CHECKS` (``choices`` alone checks membership); ``nested`` (for a field whose
    value is a :class:`Gains`) overrides its fields' search ranges for this use."""
    if choices is not None and check is None:
        check = "choice"
    if search is not None and search[0] >= search[1]:
        raise ValueError(f"a search range must be increasing, got {search}")
    spec = GainSpec(
        name="",
        unit=unit,
        meaning=meaning,
        rule=rule,
        low=None if search is None else float(search[0]),
        high=None if search is None else float(search[1]),
        log=log,
        integer=integer,
        choices=None if choices is None else tuple(choices),
        stable_low=stable[0],
        stable_high=stable[1],
        stable_note=stable_note,
        per_joint=per_joint,
    )
    metadata = {"gain": spec, "check": check, "nested": dict(nested or {})}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@dataclass(frozen=True)
class Gains:
    """The base of every controller's gains: each field validated by its ``check``.

    A subclass states its defaults on an arm by overriding :meth:`for_arm` (the class
    defaults are those of the default law, :class:`dobac_pin.control.config.LawConfig`).
    """

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            check = f.metadata.get("check")
            if check == "choice":
                checked = _choice(f.metadata["gain"].choices)(f.name, value)
            elif check is not None:
                checked = CHECKS[check](f.name, value)
            elif isinstance(f.metadata.get("gain"), GainSpec) and _nested_class(f) is not None:
                if not isinstance(value, _nested_class(f)):
                    raise ConfigError(f.name, value, f"must be a {_nested_class(f).__name__}")
                checked = value
            else:
                checked = value
            object.__setattr__(self, f.name, checked)
        self.check()

    def check(self) -> None:
        """Checks across fields (a subclass's); each field's own check has run."""

    @classmethod
    def for_arm(cls, arm, law) -> Gains:
        """The default gains on ``arm`` under the law ``law`` (the rule each field's
        ``rule`` states); the class defaults unless a subclass says otherwise."""
        return cls()

    def replace(self, **changes) -> Gains:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def memory_bytes(self, nv: int) -> float:
        """The memory [bytes] a controller of these gains allocates beyond the law's on an
        arm of nv joints (a subclass with large layers says how much)."""
        return 0.0

    def check_size(self, nv: int, runs: int = 1) -> float:
        """Refuse gains whose controller would exceed the memory budget on ``runs``
        controllers of nv joints (a subclass with large layers checks); returns the bytes."""
        return runs * self.memory_bytes(nv)


def _nested_class(f: dataclasses.Field) -> type | None:
    """The :class:`Gains` class of a nested field (from its default), or None."""
    if f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    elif f.default is not dataclasses.MISSING:
        value = f.default
    else:
        return None
    return type(value) if isinstance(value, Gains) else None


def gain_specs(cls: type[Gains] | Gains) -> tuple[GainSpec, ...]:
    """Every gain of a gains class (or instance), as records; a nested layer's gains by
    dotted names (``actor_rbf.width``), with the parent's search overrides applied."""
    cls = cls if isinstance(cls, type) else type(cls)
    if not (isinstance(cls, type) and issubclass(cls, Gains)):
        raise ConfigError("gains", cls, "must be a Gains class")
    records: list[GainSpec] = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("gain")
        if not isinstance(spec, GainSpec):
            continue
        sub = _nested_class(f)
        if sub is None:
            records.append(dataclasses.replace(spec, name=f.name))
            continue
        overrides = f.metadata.get("nested", {})
        for inner in gain_specs(sub):
            changes = dict(overrides.get(inner.name, {}))
            if "search" in changes:
                low, high = changes.pop("search")
                changes["low"], changes["high"] = float(low), float(high)
            records.append(dataclasses.replace(inner, name=f"{f.name}.{inner.name}", **changes))
    return tuple(records)


def gain_names(cls: type[Gains] | Gains) -> tuple[str, ...]:
    """The (dotted) names of every gain of a gains class."""
    return tuple(s.name for s in gain_specs(cls))


def set_gains(gains: Gains, changes: Mapping[str, Any], owner: str = "gains") -> Gains:
    """A copy of ``gains`` with the (dotted) names of ``changes`` set and validated:
    an unknown name raises :class:`GainNotFound` (did-you-mean among the valid ones,
    ``owner`` says whose), a bad value ConfigError naming ``owner.name``."""
    layers = [f.name for f in dataclasses.fields(gains) if _nested_class(f) is not None]
    valid = (*gain_names(gains), *layers)  # a layer's gains one by one, or the layer whole
    top: dict[str, Any] = {}
    inner: dict[str, dict[str, Any]] = {}
    for name, value in changes.items():
        if name not in valid:
            raise GainNotFound(f"{owner}.{name}", [f"{owner}.{v}" for v in valid])
        head, _, rest = name.partition(".")
        if rest:
            inner.setdefault(head, {})[rest] = value
        else:
            top[head] = value
    try:
        for head, sub in inner.items():
            if head in top:
                raise ConfigError(f"{owner}.{head}", top[head], "is set whole and gain by gain")
            top[head] = set_gains(getattr(gains, head), sub, f"{owner}.{head}")
        return dataclasses.replace(gains, **top)
    except ConfigError as exc:
        if exc.field.startswith(owner):
            raise
        raise ConfigError(f"{owner}.{exc.field}", exc.value, exc.requirement) from None


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested table (TOML's ``[gains.dobac.actor_rbf]``) as dotted names."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def gain_values(gains: Gains) -> dict[str, Any]:
    """Every gain's value by its dotted name (tuples for per-joint gains)."""
    values: dict[str, Any] = {}
    for spec in gain_specs(gains):
        value: Any = gains
        for part in spec.name.split("."):
            value = getattr(value, part)
        values[spec.name] = value
    return values


def parse_gain(gains: Gains, name: str, text: str, owner: str = "gains") -> Any:
    """The value of gain ``name`` written as ``text`` (a command line's ``--gain`` or
    ``--grid``), in the type of its current value: an integer, a number, true/false, a
    name, or comma-separated numbers for a per-joint gain."""
    values = gain_values(gains)
    if name not in values:
        raise GainNotFound(f"{owner}.{name}", [f"{owner}.{v}" for v in values])
    current, text = values[name], text.strip()
    where = f"{owner}.{name}"
    try:
        if isinstance(current, bool):
            if text.lower() not in ("true", "false"):
                raise ConfigError(where, text, "must be true or false")
            return text.lower() == "true"
        if isinstance(current, int):
            return int(text)
        if isinstance(current, float):
            value = float(text)
            if not math.isfinite(value):
                raise ConfigError(where, text, "must be a finite number")
            return value
        if isinstance(current, tuple):
            return tuple(float(x) for x in text.split(","))
    except ValueError:
        kind = (
            "an integer" if isinstance(current, int) else "a number (or numbers, comma-separated)"
        )
        raise ConfigError(where, text, f"must be {kind}") from None
    return text


def _number(x: float) -> str:
    return f"{x:g}"


def _search_cell(spec: GainSpec) -> str:
    if spec.choices is not None:
        return ", ".join(f"`{c}`" for c in spec.choices)
    if spec.low is None:
        return "not searched"
    scale = "integers" if spec.integer else ("log" if spec.log else "linear")
    return f"{_number(spec.low)} to {_number(spec.high)} ({scale})"


def _stable_cell(spec: GainSpec) -> str:
    if spec.stable_low is None and spec.stable_high is None:
        return "-"
    low = "" if spec.stable_low is None else _number(spec.stable_low)
    high = "" if spec.stable_high is None else _number(spec.stable_high)
    note = f": {spec.stable_note}" if spec.stable_note else ""
    return f"{low} to {high}{note}"


def gains_markdown(groups) -> str:
    """The Markdown tables of gains (docs/controllers.md's): ``groups`` is a sequence of
    (heading, gains class), one table per class (a class with no gains: one line)."""
    lines: list[str] = []
    for heading, cls in groups:
        specs = gain_specs(cls)
        lines.append(f"### {heading}")
        lines.append("")
        if not specs:
            lines.append(f"`{cls.__name__}`: no gains of its own (k1, k2 are the law's).")
            lines.append("")
            continue
        lines.append(f"`{cls.__name__}`:")
        lines.append("")
        lines.append("| gain | unit | meaning | default | search range | stable range |")
        lines.append("|---|---|---|---|---|---|")
        for s in specs:
            cells = (f"`{s.name}`", s.unit, s.meaning, s.rule, _search_cell(s), _stable_cell(s))
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        lines.append("")
    return "\n".join(lines)

"""Validated, frozen configuration dataclasses and their YAML loader.

Every configuration object in aca-gym (vehicles, rooms, scenarios, shield settings, training
hyper-parameters) is a frozen dataclass derived from :class:`Config`.  Each numeric field is declared
with :func:`param`, which records its unit and allowed range; :class:`Config` checks them all on
construction, so a bad value fails where it is written, naming the field and the allowed range::

    @dataclass(frozen=True)
    class Wing(Config):
        span: float = param(1.0, unit="m", low=0.0, low_open=True)

    Wing.from_dict({"span": -1})        # ValueError: Wing.span = -1.0 m is out of range (0, inf)
    Wing.from_dict({"spam": 1})         # ValueError: Wing: unknown key 'spam'; known keys: span

A field with a fixed set of allowed values declares them: ``param("brake", choices=("brake", "last"))``.

YAML files under ``configs/`` (installed as the package ``aca_gym.configs``) use the field names as keys.
Every config class loads the same way, with :meth:`Config.load`::

    ScenarioConfig.load("default")          # a bundled name: configs/<config_kind>/<name>.yaml
    ScenarioConfig.load("my_room.yaml")     # a YAML path
    ScenarioConfig.load({"room": {...}})    # a mapping
    ScenarioConfig.load(None)               # the class's bundled default (or its field defaults)

Malformed YAML is a one-line ValueError naming the file and the line.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import types
import typing
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import yaml

__all__ = [
    "Config",
    "param",
    "load_yaml",
    "config_file",
    "available_configs",
    "check_finite_vector",
]

C = TypeVar("C", bound="Config")


def param(
    default: Any = dataclasses.MISSING,
    *,
    unit: str = "",
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    length: int | None = None,
    choices: tuple[Any, ...] | None = None,
    convert: Callable[[Any, str], Any] | None = None,
    doc: str = "",
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """Declare a config field with its unit and allowed range.

    Parameters
    ----------
    default : object
        The default value (use ``default_factory`` for mutable defaults).
    unit : str
        Physical unit, e.g. ``"m"``, ``"m/s"``, ``"rad"``, ``"-"`` for dimensionless.
    low, high : float, optional
        Bounds of the allowed range; ``None`` means unbounded.  For vectors, every element is checked.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    length : int, optional
        For vector fields: the required number of elements.
    choices : tuple, optional
        The allowed values (e.g. strings naming a mode); any other value is a ValueError listing them.
    convert : callable, optional
        ``convert(value, label)`` turns a shorthand form into the field's declared form before the type
        and range checks (e.g. one number into a vector); ``label`` names the field for error messages.
    doc : str
        One-line meaning of the field (shown in error messages and docs).
    """
    metadata = {
        "unit": unit,
        "low": low,
        "high": high,
        "low_open": low_open,
        "high_open": high_open,
        "length": length,
        "choices": tuple(choices) if choices is not None else None,
        "convert": convert,
        "doc": doc,
    }
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def _range_text(meta: Mapping[str, Any]) -> str:
    if meta.get("choices") is not None:
        return "{" + ", ".join(str(c) for c in meta["choices"]) + "}"
    low = meta.get("low")
    high = meta.get("high")
    left = "(" if meta.get("low_open") or low is None else "["
    right = ")" if meta.get("high_open") or high is None else "]"
    low_s = "-inf" if low is None else f"{low:g}"
    high_s = "inf" if high is None else f"{high:g}"
    return f"{left}{low_s}, {high_s}{right}"


def _in_range(value: float, meta: Mapping[str, Any]) -> bool:
    low, high = meta.get("low"), meta.get("high")
    if low is not None and (value < low or (meta.get("low_open") and value == low)):
        return False
    if high is not None and (value > high or (meta.get("high_open") and value == high)):
        return False
    return True


def check_finite_vector(name: str, value: Any, length: int | None = None) -> np.ndarray:
    """Convert ``value`` to a finite float64 vector, or raise naming ``name``.

    Parameters
    ----------
    name : str
        The field's name, used in the error message.
    value : array_like
        The candidate vector.
    length : int, optional
        Required number of elements.

    Returns
    -------
    numpy.ndarray
        float64 array of shape ``(length,)``.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a vector of numbers, got {value!r}") from exc
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        want = f"{length} numbers" if length is not None else "a flat list of numbers"
        raise ValueError(f"{name} must be {want}, got shape {arr.shape} ({value!r})")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    """Resolved type hints of a dataclass (cached: resolving them is slow, and configs are built often)."""
    return typing.get_type_hints(cls)


def _strip_optional(tp: Any) -> tuple[Any, bool]:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0], True
    return tp, False


def _convert_field(owner: str, f: dataclasses.Field, tp: Any, value: Any) -> Any:
    """Apply the field's ``convert`` (if any), then coerce the value to the field's declared type."""
    convert = f.metadata.get("convert") if f.metadata else None
    if convert is not None:
        value = convert(value, f"{owner}.{f.name}")
    return _coerce(owner, f.name, tp, value)


def _coerce(owner: str, name: str, tp: Any, value: Any) -> Any:
    """Convert a YAML/dict value to the field's declared type, or raise a clear TypeError."""
    label = f"{owner}.{name}"
    tp, optional = _strip_optional(tp)
    if value is None:
        if optional:
            return None
        raise TypeError(f"{label} must not be empty (null)")
    origin = typing.get_origin(tp)
    if isinstance(tp, type) and issubclass(tp, Config):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise TypeError(f"{label} must be a mapping of {tp.__name__} fields, got {value!r}")
        return tp.from_dict(value, where=label)
    if origin is tuple:
        args = typing.get_args(tp)
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise TypeError(f"{label} must be a list, got {value!r}")
        items = list(value)
        elem = args[0] if args else Any
        return tuple(_coerce(owner, f"{name}[{i}]", elem, v) for i, v in enumerate(items))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TypeError(f"{label} must be a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise TypeError(f"{label} must be an integer, got {value!r}")
        return int(value)
    if tp is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{label} must be true or false, got {value!r}")
        return bool(value)
    if tp is str:
        if not isinstance(value, str):
            raise TypeError(f"{label} must be a string, got {value!r}")
        return value
    return value


@dataclasses.dataclass(frozen=True)
class Config:
    """Base of every configuration dataclass: typed, range-checked, immutable.

    Subclasses declare fields with :func:`param` and may override :meth:`_validate` for checks that
    involve several fields (raise ``ValueError`` naming the fields).  A subclass with bundled YAML files
    names their folder in ``config_kind`` (``configs/<config_kind>/``) and, where it has one, the bundled
    file that ``load(None)`` gives in ``default_config``.
    """

    #: Folder of the bundled YAML files under ``configs/`` (None: no bundled files; paths still load).
    config_kind: ClassVar[str | None] = None
    #: Bundled name that ``load(None)`` loads (None: ``load(None)`` gives the field defaults).
    default_config: ClassVar[str | None] = None

    def __post_init__(self) -> None:
        hints = _field_types(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            coerced = _convert_field(type(self).__name__, f, hints.get(f.name, Any), value)
            if coerced is not value:
                object.__setattr__(self, f.name, coerced)
            self._check_field(f, coerced)
        self._validate()

    def _check_field(self, f: dataclasses.Field, value: Any) -> None:
        meta = f.metadata
        if not meta or value is None:
            return
        label = f"{type(self).__name__}.{f.name}"
        choices = meta.get("choices")
        if choices is not None:
            if value not in choices:
                raise ValueError(f"{label} = {value!r} must be one of {', '.join(repr(c) for c in choices)}")
            return
        unit = f" {meta['unit']}" if meta.get("unit") and meta["unit"] != "-" else ""
        if isinstance(value, tuple) and value and all(isinstance(v, (int, float)) for v in value):
            if meta.get("length") is not None and len(value) != meta["length"]:
                raise ValueError(f"{label} must have {meta['length']} elements, got {len(value)}: {value}")
            for v in value:
                if not math.isfinite(v):
                    raise ValueError(f"{label} must be finite, got {value}")
                if not _in_range(v, meta):
                    raise ValueError(f"{label} = {list(value)}{unit}: every element must lie in {_range_text(meta)}")
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            if isinstance(value, float) and math.isnan(value):
                raise ValueError(f"{label} must be a number, got NaN")
            if not _in_range(value, meta):
                raise ValueError(f"{label} = {value:g}{unit} is out of range {_range_text(meta)}")
        elif isinstance(value, tuple) and meta.get("length") is not None and len(value) != meta["length"]:
            raise ValueError(f"{label} must have {meta['length']} elements, got {len(value)}")

    def _validate(self) -> None:
        """Cross-field checks; override in subclasses."""

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls: type[C], data: Mapping[str, Any], *, where: str | None = None) -> C:
        """Build from a mapping, rejecting unknown keys by name.

        Parameters
        ----------
        data : Mapping
            Field names to values (as read from YAML).
        where : str, optional
            Prefix for error messages (e.g. the file or the enclosing field).
        """
        label = where or cls.__name__
        if not isinstance(data, Mapping):
            raise TypeError(f"{label} must be a mapping, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{label}: unknown key {unknown[0]!r}; known keys: {', '.join(sorted(known))}")
        hints = _field_types(cls)
        by_name = {f.name: f for f in dataclasses.fields(cls)}
        kwargs = {k: _convert_field(label, by_name[k], hints.get(k, Any), v) for k, v in data.items()}
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls: type[C], path: str | Path) -> C:
        """Load from a YAML file whose keys are this dataclass's fields."""
        return cls.from_dict(load_yaml(path), where=str(path))

    @classmethod
    def load(cls: type[C], source: Any = None) -> C:
        """The one way to get a config: from an instance, a mapping, a bundled name, a YAML path or None.

        Parameters
        ----------
        source : Config, Mapping, str, Path or None
            An instance of this class (returned as is); a mapping of field names to values; the name of
            a bundled file ``configs/<config_kind>/<name>.yaml``; a path ending in ``.yaml``/``.yml``; or
            None for the bundled ``default_config`` (the field defaults where the class has none).

        Raises
        ------
        ValueError
            For an unknown bundled name (the message lists the available ones), a missing file,
            malformed YAML (naming the file and the line), an unknown key or a bad value.
        TypeError
            For a source of another type.
        """
        if source is None:
            if cls.default_config is None:
                return cls()
            source = cls.default_config
        if isinstance(source, cls):
            return source
        if isinstance(source, Mapping):
            return cls.from_dict(source, where=cls.__name__)
        if isinstance(source, (str, Path)):
            if cls.config_kind is not None:
                return cls.from_yaml(config_file(cls.config_kind, source))
            path = Path(source)
            if path.suffix not in (".yaml", ".yml"):
                raise ValueError(f"{cls.__name__} has no bundled configs: {str(source)!r} must be a .yaml path")
            if not path.is_file():
                raise ValueError(f"{cls.__name__} config file {path} does not exist")
            return cls.from_yaml(path)
        raise TypeError(
            f"{cls.__name__}.load needs a {cls.__name__}, a mapping, a bundled name or a YAML path, got {source!r}"
        )

    def replace(self: C, **changes: Any) -> C:
        """A copy with some fields changed (validated again)."""
        return self.from_dict({**self.to_dict(), **changes}, where=type(self).__name__)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form (lists, not tuples), suitable for YAML/JSON."""

        def plain(v: Any) -> Any:
            if isinstance(v, Config):
                return v.to_dict()
            if isinstance(v, tuple):
                return [plain(x) for x in v]
            return v

        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def describe(cls) -> str:
        """A table of the fields: name, default, unit, allowed range, meaning."""
        rows = []
        for f in dataclasses.fields(cls):
            m = f.metadata
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                default = "(required)"
            rows.append(
                f"{f.name:28s} {default!s:18s} {m.get('unit', ''):8s} "
                f"{_range_text(m) if m else '':16s} {m.get('doc', '')}"
            )
        return "\n".join(rows)


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads YAML 1.2 floats without a decimal point (``2e-06``, ``1E3``) as
    numbers; YAML 1.1, which PyYAML follows, reads them as strings, and a config field then rejected the number
    a user wrote."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"), list("-+0123456789")
)


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping; raise ValueError naming the file if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file {path} does not exist")
    with path.open("r", encoding="utf-8") as fh:
        try:
            data = yaml.load(fh, Loader=_Loader)  # noqa: S506  (a SafeLoader)
        except yaml.YAMLError as exc:
            raise ValueError(_yaml_error_text(path, exc)) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def _yaml_error_text(path: Path, exc: yaml.YAMLError) -> str:
    """One line: the file, the line (1-based) and what the YAML parser found wrong."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f"{path}, line {mark.line + 1}, column {mark.column + 1}" if mark is not None else str(path)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    context = getattr(exc, "context", None)
    what = f"{context}: {problem}" if context else problem
    return f"{where}: malformed YAML ({' '.join(str(what).split())})"


def _config_root() -> Path:
    return Path(str(resources.files("aca_gym.configs")))


def available_configs(kind: str) -> list[str]:
    """Names (file stems) of the bundled YAML configs of a kind: vehicles, scenarios, models, shields, train."""
    folder = _config_root() / kind
    if not folder.is_dir():
        known = sorted(p.name for p in _config_root().iterdir() if p.is_dir() and not p.name.startswith("_"))
        raise ValueError(f"unknown config kind {kind!r}; known: {', '.join(known)}")
    return sorted(p.stem for p in folder.glob("*.yaml"))


def config_file(kind: str, name: str | Path) -> Path:
    """Path of a bundled config ``configs/<kind>/<name>.yaml``, or of ``name`` if it is a YAML path.

    Raises
    ------
    ValueError
        If no such config exists; the message lists the available names.
    """
    candidate = Path(name)
    if candidate.suffix in (".yaml", ".yml"):
        if not candidate.is_file():
            raise ValueError(f"{kind} config file {candidate} does not exist")
        return candidate
    path = _config_root() / kind / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(
            f"unknown {kind[:-1] if kind.endswith('s') else kind} {str(name)!r}; "
            f"available: {', '.join(available_configs(kind))}"
        )
    return path

"""A scenario's parameter dataclass as command-line flags and TOML keys, defaults written once.

Each field declared with :func:`warpsph.io.params.param` becomes one flag (``--name-with-dashes``
unless it names its own) whose default is the field's default and whose help is its help text;
a :func:`~warpsph.io.params.nested` dataclass (a material, the numerics) contributes its own fields,
with a prefix (``--matrix-youngs-modulus``) and a TOML table (``[materials.matrix]``) if it declares
them. Flags parse the type (an integer, a finite number, one of the choices); the ranges are the
dataclass's ``validate()``, so a file and the command line share one validation.
"""

from __future__ import annotations

import argparse
import math
import typing
from dataclasses import MISSING, dataclass, fields
from pathlib import Path


EXIT_OK, EXIT_USAGE, EXIT_UNSTABLE, EXIT_INTERRUPTED = 0, 2, 3, 130
"""warpsph's exit codes: finished, bad input, the run went unstable, interrupted (a checkpoint written)."""


class UsageError(Exception):
    """Bad input: the message is printed as one line, the exit code is 2."""


@dataclass(frozen=True)
class Option:
    """One parameter as a flag and a TOML key."""

    dest: str
    """Key in the parsed values: the field name, or 'nested.field' under a prefixed nested field."""
    flag: str
    key: str
    """TOML key: the flag without '--', inside ``table`` if that is set."""
    table: str | None
    kind: type
    """int, float, str or bool (a switch)."""
    default: object
    help: str
    metavar: str | None
    choices: tuple | None
    group: str
    nargs: int | None = None
    """Values a tuple field takes (``--crop Z0 Z1 Y0 Y1 X0 X1``; a TOML list); None: one."""


def _kind(annotation) -> type:
    """int, float, str or bool of a field's annotation (``X | None`` gives X; ``tuple[X, ...]`` X)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    kind = args[0] if args else annotation
    return typing.get_args(kind)[0] if typing.get_origin(kind) is tuple else kind


def _nargs(annotation) -> int | None:
    """The length of a ``tuple[X, X, ...]`` annotation (``| None`` allowed); None for one value."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    kind = args[0] if args else annotation
    return len(typing.get_args(kind)) if typing.get_origin(kind) is tuple else None


def _is_nested(f) -> bool:
    return "factory" in f.metadata


def options(cls, base=None, prefix: str = "", dest_prefix: str = "", table: str | None = None,
            group: str = "parameters") -> list[Option]:
    """The flags of a parameters dataclass, nested ones flattened; base: the instance whose values
    are the defaults (None: the class defaults)."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in fields(cls):
        meta = f.metadata
        if _is_nested(f):
            if meta["optional"]:
                sub_cls, sub_base = meta["factory"], None
            else:
                sub_base = getattr(base, f.name) if base is not None else meta["factory"]()
                sub_cls = type(sub_base)
            sub_dest = f"{dest_prefix}{f.name}." if meta["prefix"] else dest_prefix
            out += options(sub_cls, sub_base, prefix + meta["prefix"], sub_dest, meta["table"] or table,
                           meta["title"])
            if meta["optional"]:
                out = [o if not o.dest.startswith(sub_dest) else _without_default(o) for o in out]
            continue
        if "help" not in meta:
            continue
        default = getattr(base, f.name) if base is not None else (f.default if f.default is not MISSING else None)
        flag = meta["flag"] or f"--{prefix}{f.name.replace('_', '-')}"
        key = flag[2:] if not prefix else flag[2 + len(prefix):]
        out.append(Option(f"{dest_prefix}{f.name}", flag, key, table, _kind(hints[f.name]), default, meta["help"],
                          meta["metavar"], tuple(meta["choices"]) if meta["choices"] else None, group,
                          _nargs(hints[f.name])))
    return out


def _without_default(option: Option) -> Option:
    return Option(option.dest, option.flag, option.key, option.table, option.kind, None, option.help, option.metavar,
                  option.choices, option.group, option.nargs)


def number(kind: str, low=None, low_open=True, integer=False, high=None):
    """An argparse type: a number (finite, optionally bounded); argparse names the flag."""
    def parse(text):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {'an integer' if integer else 'a number'} (got {text!r})")
        if not integer and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite (got {text!r})")
        if low is not None and (value <= low if low_open else value < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if low_open else '>='} {low} (got {text!r})")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high} (got {text!r})")
        return value

    parse.__name__ = kind
    return parse


def add_arguments(parser: argparse.ArgumentParser, opts: list[Option]) -> None:
    """One flag per option, in argument groups by their titles."""
    groups = {}
    for o in opts:
        group = groups.get(o.group) or groups.setdefault(o.group, parser.add_argument_group(o.group))
        if o.kind is bool:
            group.add_argument(o.flag, dest=o.dest, action="store_true", default=o.default, help=o.help)
            continue
        kind = {int: number("int", integer=True), float: number("float")}.get(o.kind)
        metavar = o.metavar if o.choices is None else None
        if o.nargs is not None and metavar is not None and " " in metavar:
            metavar = tuple(metavar.split())
        group.add_argument(o.flag, dest=o.dest, metavar=metavar, type=kind, nargs=o.nargs,
                           choices=o.choices, default=o.default, help=o.help)


def build(cls, values: dict, base=None, dest_prefix: str = ""):
    """The parameters dataclass of parsed values (dest -> value); nested ones built in turn."""
    kwargs = {}
    for f in fields(cls):
        meta = f.metadata
        if _is_nested(f):
            sub_dest = f"{dest_prefix}{f.name}." if meta["prefix"] else dest_prefix
            if meta["optional"]:
                kwargs[f.name] = _build_optional(f, values, sub_dest)
            else:
                sub_base = getattr(base, f.name) if base is not None else meta["factory"]()
                kwargs[f.name] = build(type(sub_base), values, sub_base, sub_dest)
        elif "help" in meta and f"{dest_prefix}{f.name}" in values:
            value = values[f"{dest_prefix}{f.name}"]
            kwargs[f.name] = tuple(value) if isinstance(value, list) else value
        elif base is not None:
            kwargs[f.name] = getattr(base, f.name)
    return cls(**kwargs)


def _build_optional(f, values: dict, sub_dest: str):
    """An optional nested dataclass: None unless some of its values are given."""
    meta = f.metadata
    sub_cls = meta["factory"]
    given = {g.name: values[sub_dest + g.name] for g in fields(sub_cls) if values.get(sub_dest + g.name) is not None}
    if not given:
        return None
    required = meta["required"](given) if callable(meta["required"]) else meta["required"]
    missing = [name for name in required if name not in given]
    if missing:
        table = meta["table"] or f.name
        raise UsageError(f"material [{table}] is incomplete: it needs "
                         f"{', '.join(k.replace('_', '-') for k in missing)} "
                         f"(given: {', '.join(k.replace('_', '-') for k in given)})")
    return sub_cls(**{**meta["fallback"], **given})


def as_values(params, dest_prefix: str = "") -> dict:
    """Inverse of :func:`build`: dest -> value of a parameters instance (resume, studies)."""
    out = {}
    for f in fields(params):
        value = getattr(params, f.name)
        if _is_nested(f):
            sub_dest = f"{dest_prefix}{f.name}." if f.metadata["prefix"] else dest_prefix
            if value is not None:
                out.update(as_values(value, sub_dest))
        elif "help" in f.metadata:
            out[f"{dest_prefix}{f.name}"] = value
    return out


def from_record(cls, data: dict):
    """A parameters dataclass from run.json's plain data (as warpsph.io.params.as_record wrote it)."""
    kwargs = {}
    for f in fields(cls):
        if f.name not in data:
            continue
        value = data[f.name]
        if _is_nested(f) and value is not None:
            sub_cls = f.metadata["factory"] if f.metadata["optional"] else type(f.metadata["factory"]())
            value = from_record(sub_cls, value)
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[f.name] = value
    return cls(**kwargs)


def parse(cls, argv: list[str], base=None):
    """A parameters instance from flags alone (no run options), validated: for studies and tests."""
    parser = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    opts = options(cls, base)
    add_arguments(parser, opts)
    try:
        namespace = parser.parse_args(argv)
    except argparse.ArgumentError as error:
        raise UsageError(str(error))
    params = build(cls, vars(namespace), base)
    params.validate()
    return params


def config_defaults(parser: argparse.ArgumentParser, opts: list[Option], path: Path) -> dict:
    """A TOML scenario file as parser defaults (dest -> value), each value checked by its flag's own
    type and choices. Keys are the flags without '--'; a nested option's keys sit in its table."""
    import tomllib

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise UsageError(f"--config {str(path)!r} cannot be read ({error.strerror or error})")
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise UsageError(f"--config {str(path)!r} is not valid TOML ({error})")
    tables = {o.dest: o.table for o in opts}
    actions = {}
    for a in parser._actions:
        if a.option_strings and a.option_strings[0].startswith("--") and a.dest not in ("help", "config"):
            option = next((o for o in opts if o.dest == a.dest), None)
            key = option.key if option is not None else a.option_strings[0][2:]
            actions[f"{tables[a.dest]}.{key}" if tables.get(a.dest) else key] = a
    known_tables = sorted({t for t in tables.values() if t})
    defaults = {}
    for key, value in _flatten(data, known_tables):
        action = actions.get(key) or actions.get(key.replace("_", "-"))
        if action is None:
            defaults_error(key, actions, known_tables)
        defaults[action.dest] = _converted(key, value, action)
    return defaults


def _flatten(data: dict, known_tables: list[str], prefix: str = ""):
    """(dotted key, value) of a TOML document, descending into the known tables."""
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if not isinstance(value, dict):
            yield dotted, value
            continue
        if not any(t == dotted or t.startswith(dotted + ".") for t in known_tables):
            raise UsageError(f"config table [{dotted}] is unknown (allowed: "
                             f"{', '.join(f'[{t}]' for t in known_tables) or 'none'})")
        yield from _flatten(value, known_tables, dotted + ".")


def defaults_error(key: str, actions: dict, known_tables: list[str]) -> None:
    table = key.rsplit(".", 1)[0] if "." in key else None
    if table is not None and table in known_tables:
        allowed = sorted(k.rsplit(".", 1)[1] for k in actions if k.startswith(table + "."))
        raise UsageError(f"config key {key.rsplit('.', 1)[1]!r} in [{table}] is unknown (allowed: "
                         f"{', '.join(allowed)})")
    raise UsageError(f"config key {key!r} is unknown (allowed: "
                     f"{', '.join(sorted(k for k in actions if '.' not in k))})")


def _single(action):
    """The same flag taking one value (to convert a TOML list's items one by one)."""
    import copy

    one = copy.copy(action)
    one.nargs = None
    return one


def _converted(key: str, value, action):
    """A TOML value through its flag's type and choices."""
    if action.nargs == 0:  # a switch
        if not isinstance(value, bool):
            raise UsageError(f"config key {key!r} must be true or false (got {value!r})")
        return value
    if action.nargs is not None and action.nargs != 0:  # a tuple field: a list of that many values
        if not isinstance(value, list) or len(value) != action.nargs:
            raise UsageError(f"config key {key!r} must be a list of {action.nargs} values (got {value!r})")
        return [_converted(key, item, _single(action)) for item in value]
    is_path = action.type is not None and getattr(action.type, "__name__", "") in ("Path", "directory")
    if isinstance(value, (bool, dict, list)) or (action.type is not None and isinstance(value, str) and not is_path):
        kind = "a path" if is_path else "a number" if action.type else "a string"
        raise UsageError(f"config key {key!r} must be {kind} (got {value!r})")
    try:
        converted = action.type(str(value)) if action.type is not None else str(value)
    except argparse.ArgumentTypeError as error:
        raise UsageError(f"config key {key!r} {error}")
    if action.choices is not None and converted not in action.choices:
        raise UsageError(f"config key {key!r} must be one of {', '.join(map(str, action.choices))} (got {value!r})")
    return converted

"""The muscle-and-obstacle file: a YAML document with a JSON schema, read with ``yaml.safe_load``.

It holds, in SI units (m, N, rad) and in body frames, everything about the model that a URDF cannot
say: joint centres, the scapulothoracic ellipsoid, wrap obstacles, muscles (path points, moving
points as splines, wraps in order, Hill parameters) and the Garner & Pandy alias table. The schema is
checked on every load, so a malformed file fails with a message naming the offending entry.

The file is read with a loader that refuses YAML anchors and aliases (``&a`` / ``*a``): the generated
files never use them, and a few hundred bytes of nested aliases ("billion laughs") would otherwise
expand into billions of entries when validated. Every number must be finite (YAML's ``.inf`` and
``.nan`` are floats, which the schema alone would accept).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from shoulder_pin.errors import ModelFileError

__all__ = ["FORMAT", "SCHEMA", "check_finite_numbers", "dump_model_file", "load_model_file", "validate_model_data"]

FORMAT = "shoulder_pin.model/1"

_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_MAT3 = {"type": "array", "items": _VEC3, "minItems": 3, "maxItems": 3}
_SPLINE = {
    "type": "object",
    "required": ["x", "y", "scale"],
    "properties": {
        "x": {"type": "array", "items": {"type": "number"}, "minItems": 2},
        "y": {"type": "array", "items": {"type": "number"}, "minItems": 2},
        "scale": {"type": "number"},
    },
    "additionalProperties": False,
}
_POINT = {
    "type": "object",
    "required": ["name", "body"],
    "properties": {
        "name": {"type": "string"},
        "body": {"type": "string"},
        "location": _VEC3,
        "coordinate": {"type": "string"},
        "x": _SPLINE,
        "y": _SPLINE,
        "z": _SPLINE,
    },
    "oneOf": [{"required": ["location"]}, {"required": ["coordinate", "x", "y", "z"]}],
    "additionalProperties": False,
}
_WRAP_OBJECT = {
    "type": "object",
    "required": ["name", "type", "body", "translation", "rotation", "quadrant", "active"],
    "properties": {
        "name": {"type": "string"},
        "type": {"enum": ["sphere", "cylinder", "ellipsoid"]},
        "body": {"type": "string"},
        "translation": _VEC3,
        "rotation": _MAT3,
        "rotation_xyz_body": _VEC3,
        "radius": {"type": "number", "exclusiveMinimum": 0},
        "length": {"type": "number", "exclusiveMinimum": 0},
        "radii": {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 3, "maxItems": 3},
        "quadrant": {"enum": ["all", "+x", "-x", "+y", "-y", "+z", "-z", "x", "y", "z"]},
        "active": {"type": "boolean"},
    },
    "allOf": [
        {"if": {"properties": {"type": {"const": "sphere"}}}, "then": {"required": ["radius"]}},
        {"if": {"properties": {"type": {"const": "cylinder"}}}, "then": {"required": ["radius", "length"]}},
        {"if": {"properties": {"type": {"const": "ellipsoid"}}}, "then": {"required": ["radii"]}},
    ],
    "additionalProperties": False,
}
_MUSCLE = {
    "type": "object",
    "required": [
        "name",
        "points",
        "wraps",
        "max_isometric_force",
        "optimal_fiber_length",
        "tendon_slack_length",
        "pennation_angle",
    ],
    "properties": {
        "name": {"type": "string"},
        "points": {"type": "array", "items": _POINT, "minItems": 2},
        "wraps": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["object", "method"],
                "properties": {
                    "object": {"type": "string"},
                    "method": {"enum": ["hybrid", "midpoint", "axial"]},
                    "range": {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2},
                },
                "additionalProperties": False,
            },
        },
        "max_isometric_force": {"type": "number", "exclusiveMinimum": 0},
        "optimal_fiber_length": {"type": "number", "exclusiveMinimum": 0},
        "tendon_slack_length": {"type": "number", "minimum": 0},
        "pennation_angle": {"type": "number", "minimum": 0, "maximum": 1.5},
        "max_contraction_velocity": {"type": "number", "exclusiveMinimum": 0},
        "rigid_tendon_in_source": {"type": "boolean"},
    },
    "additionalProperties": False,
}
_JOINT = {
    "type": "object",
    "required": ["parent", "child", "centre_in_parent", "centre_in_child", "sequence"],
    "properties": {
        "parent": {"type": "string"},
        "child": {"type": "string"},
        "centre_in_parent": _VEC3,
        "centre_in_child": _VEC3,
        "sequence": {"type": "string"},
        "source": {"type": "string"},
    },
    "additionalProperties": False,
}
SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "shoulder_pin muscle-and-obstacle model file",
    "type": "object",
    "required": ["format", "source", "gravity", "joints", "coordinates", "scapulothoracic", "wrap_objects", "muscles", "aliases"],
    "properties": {
        "format": {"const": FORMAT},
        "source": {"type": "object"},
        "gravity": _VEC3,
        "joints": {
            "type": "object",
            "required": ["sc", "ac", "gh"],
            "properties": {"sc": _JOINT, "ac": _JOINT, "gh": _JOINT},
            "additionalProperties": False,
        },
        "coordinates": {
            "type": "object",
            "additionalProperties": {
                "type": "object",
                "required": ["joint", "axes", "default", "range"],
                "properties": {
                    "joint": {"type": "string"},
                    "axes": {"type": "array", "items": _VEC3},
                    "index": {"type": "integer", "minimum": 0},
                    "default": {"type": "number"},
                    "range": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
                },
                "additionalProperties": False,
            },
        },
        "scapulothoracic": {
            "type": "object",
            "required": ["centre", "radii", "rotation", "landmarks"],
            "properties": {
                "centre": _VEC3,
                "radii": {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 3,
                          "maxItems": 3},
                "rotation": _MAT3,
                "rotation_xyz_body": _VEC3,
                "landmarks": {"type": "array", "items": {"type": "string"}, "minItems": 1},
            },
            "additionalProperties": False,
        },
        "wrap_objects": {"type": "array", "items": _WRAP_OBJECT},
        "muscles": {"type": "array", "items": _MUSCLE, "minItems": 1},
        "aliases": {
            "type": "object",
            "additionalProperties": {"type": "array", "items": {"type": "string"}, "minItems": 1},
        },
    },
    "additionalProperties": False,
}


class _NoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses anchors and aliases while composing, before any object is built."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            kind, sign = ("alias", "*") if isinstance(event, yaml.AliasEvent) else ("anchor", "&")
            mark = event.start_mark
            raise ModelFileError(f"{mark.name}, line {mark.line + 1}: YAML {kind} '{sign}{event.anchor}' is not "
                                 "allowed in model files (anchors and aliases can expand without bound); "
                                 "write the value out")
        return super().compose_node(parent, index)


def _entry(path: tuple[Any, ...]) -> str:
    """``("muscles", 3, "optimal_fiber_length")`` → ``muscles[3].optimal_fiber_length``."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def check_finite_numbers(data: Any, where: str = "model file") -> None:
    """Refuse any number in ``data`` (nested dicts and lists) that is not finite or too large for a float.

    Raises:
        ModelFileError: naming the entry, e.g. ``muscles[3].optimal_fiber_length = inf``.
    """
    stack: list[tuple[tuple[Any, ...], Any]] = [((), data)]
    while stack:  # iterative: a deeply nested file cannot exhaust the recursion limit
        path, value = stack.pop()
        if isinstance(value, dict):
            stack.extend(((*path, k), v) for k, v in reversed(list(value.items())))
        elif isinstance(value, (list, tuple)):
            stack.extend(((*path, i), v) for i, v in reversed(list(enumerate(value))))
        elif isinstance(value, bool):
            continue
        elif isinstance(value, float) and not math.isfinite(value):
            raise ModelFileError(f"{where}: {_entry(path)} = {value}: must be a finite number")
        elif isinstance(value, int) and abs(value) > 2**1023:
            raise ModelFileError(f"{where}: {_entry(path)} is an integer of {value.bit_length()} bits: too large "
                                 "for a float; expected a finite number")


def validate_model_data(data: Any, where: str = "model file") -> dict[str, Any]:
    """Check ``data`` against :data:`SCHEMA` and the cross-references the schema cannot express.

    Every number must be finite (:func:`check_finite_numbers`), before the schema is checked.

    Raises:
        ModelFileError: naming the first offending entry and what is valid.
    """
    check_finite_numbers(data, where)
    try:
        jsonschema.validate(data, SCHEMA)
    except jsonschema.ValidationError as exc:
        loc = "/".join(str(p) for p in exc.absolute_path) or "(top level)"
        raise ModelFileError(f"{where}: invalid entry at {loc}: {exc.message}") from None
    names = {w["name"] for w in data["wrap_objects"]}
    muscles = {m["name"] for m in data["muscles"]}
    for m in data["muscles"]:
        for w in m["wraps"]:
            if w["object"] not in names:
                raise ModelFileError(
                    f"{where}: muscle {m['name']} wraps over unknown obstacle {w['object']!r}; "
                    f"known obstacles: {', '.join(sorted(names))}"
                )
    for alias, targets in data["aliases"].items():
        unknown = [t for t in targets if t not in muscles]
        if unknown:
            raise ModelFileError(f"{where}: alias {alias} names unknown muscles {unknown}")
    return data


def load_model_file(path: str | Path) -> dict[str, Any]:
    """Read and validate a muscle-and-obstacle YAML file.

    The loader is ``yaml.SafeLoader`` (no code execution, no Python tags) that also refuses anchors and
    aliases, so nothing in the file can expand while it is read or validated.

    Raises:
        ModelFileError: the file is missing or unreadable, is not UTF-8 YAML, uses an anchor or alias, has
            a non-finite number, or does not follow the schema; the message names the file and entry.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"muscle-and-obstacle file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ModelFileError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot be read ({exc.strerror})") from None
    loader = _NoAliasLoader(text)
    loader.name = str(path)
    try:
        data = loader.get_single_data()
    except yaml.YAMLError as exc:
        raise ModelFileError(f"{path}: not valid YAML ({exc})") from None
    except RecursionError:
        raise ModelFileError(f"{path}: nested too deeply to be a model file") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ModelFileError(f"{path}: not a readable YAML value ({exc})") from None
    finally:
        loader.dispose()
    return validate_model_data(data, str(path))


def _plain(value: Any) -> Any:
    """Nested containers with numpy scalars and tuples turned into plain Python floats and lists."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalar or array
        return _plain(value.tolist())
    if isinstance(value, float):
        return value + 0.0  # turns -0.0 into 0.0 so the text is stable
    return value


def dump_model_file(data: dict[str, Any], header: str) -> str:
    """Serialise validated model data as YAML text, with ``header`` as leading comment lines."""
    data = _plain(data)
    validate_model_data(data, "generated model data")
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=110, allow_unicode=False)
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comment + body

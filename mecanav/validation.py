"""What a person typed, held to the types: unknown fields refused, enums spelled out.

Messages accept fields they do not know (old readers must take new
payloads), so msgspec alone lets a typo pass as a default: ``{"twist":
{"linaer": {"x": 0.2}}}`` is a zero twist. JSON typed at the command line is
checked here against the type's fields, as a config file is; the wire
decoding the services use stays as it is.

A msgspec error on an enum names the value that came, not the ones that are
allowed: :func:`explain` adds them, for config files and typed messages alike::

    Invalid enum value 'fast' - at `$.lidar.model` (allowed: 'delta2a', 'ld06', …)
"""

from __future__ import annotations

import difflib
import re
from typing import Any, TypeVar

import msgspec
import msgspec.inspect as mi

T = TypeVar("T")

_AT = re.compile(r" - at `(\$[^`]*)`$")
_STEP = re.compile(r"\.([^.\[]+)|\[([^\]]*)\]")


def decode_json_strict(payload: bytes, type_: type[T]) -> T:
    """``payload`` (JSON) as ``type_``, refusing any field ``type_`` does not
    have; raises ``msgspec.DecodeError`` or ``msgspec.ValidationError`` whose
    text names the field, its path and the nearest known field."""
    try:
        message = msgspec.json.decode(payload, type=type_)
    except msgspec.ValidationError as err:
        raise msgspec.ValidationError(explain(err, type_)) from None
    problem = unknown_field(msgspec.json.decode(payload), mi.type_info(type_), "$")
    if problem:
        raise msgspec.ValidationError(problem)
    return message


def unknown_field(data: Any, info: mi.Type, path: str) -> str | None:
    """The first field in ``data`` (builtins of a value that decoded as
    ``info``) that ``info`` does not know, as msgspec would word it; or None."""
    match info:
        case mi.Metadata():
            return unknown_field(data, info.type, path)
        case mi.StructType() if isinstance(data, dict):
            fields = {f.encode_name: f for f in info.fields}
            for key, value in data.items():
                if key == info.tag_field:
                    continue
                if key not in fields:
                    near = difflib.get_close_matches(key, fields, n=1)
                    hint = f" (did you mean `{near[0]}`?)" if near else ""
                    return f"Object contains unknown field `{key}`{hint} - at `{path}`"
                found = unknown_field(value, fields[key].type, f"{path}.{key}")
                if found:
                    return found
        case mi.UnionType():
            member = _member_for(data, info)
            return None if member is None else unknown_field(data, member, path)
        case mi.ListType() | mi.VarTupleType() | mi.SetType() | mi.FrozenSetType():
            for i, item in enumerate(data if isinstance(data, list) else []):
                found = unknown_field(item, info.item_type, f"{path}[{i}]")
                if found:
                    return found
        case mi.TupleType() if isinstance(data, list):
            pairs = zip(data, info.item_types, strict=False)
            for i, (item, item_info) in enumerate(pairs):
                found = unknown_field(item, item_info, f"{path}[{i}]")
                if found:
                    return found
        case mi.DictType() if isinstance(data, dict):
            for key, value in data.items():
                found = unknown_field(value, info.value_type, f"{path}[{key!r}]")
                if found:
                    return found
    return None


def _member_for(data: Any, union: mi.UnionType) -> mi.Type | None:
    """The struct member of ``union`` that decoded the object ``data``: by its
    tag, or the only struct; None for anything else."""
    if not isinstance(data, dict):
        return None
    structs = [t for t in union.types if isinstance(t, mi.StructType)]
    for struct in structs:
        if struct.tag_field is not None and data.get(struct.tag_field) == struct.tag:
            return struct
    return structs[0] if len(structs) == 1 else None


def explain(err: msgspec.ValidationError, type_: type) -> str:
    """``err``'s text, with the allowed values when it refused an enum value
    (or a ``type`` tag) at a path of ``type_``."""
    text = str(err)
    at = _AT.search(text)
    if at is None or not text.startswith(("Invalid enum value", "Invalid value")):
        return text
    allowed = _allowed_at(mi.type_info(type_), at.group(1))
    if not allowed:
        return text
    return f"{text} (allowed: {', '.join(repr(v) for v in allowed)})"


def _allowed_at(info: mi.Type, path: str) -> tuple:
    """The enum values (or the tag) of the field at ``path`` (``$.a.b[0]``)."""
    steps = [name or index for name, index in _STEP.findall(path.removeprefix("$"))]
    for i, step in enumerate(steps):
        info = _unwrap(info)
        if isinstance(info, mi.UnionType):
            structs = [t for t in info.types if isinstance(t, mi.StructType)]
            info = next((s for s in structs if _field(s, step)), info)
        if isinstance(info, mi.StructType):
            if step == info.tag_field and i == len(steps) - 1:
                return (info.tag,)
            field = _field(info, step)
            if field is None:
                return ()
            info = field.type
        elif isinstance(info, mi.ListType | mi.VarTupleType | mi.SetType):
            info = info.item_type
        elif isinstance(info, mi.TupleType) and step.isdigit():
            info = info.item_types[int(step)]
        elif isinstance(info, mi.DictType):
            info = info.value_type
        else:
            return ()
    return _enum_values(_unwrap(info))


def _enum_values(info: mi.Type) -> tuple:
    match info:
        case mi.LiteralType():
            return info.values
        case mi.EnumType():
            return tuple(member.value for member in info.cls)
        case mi.UnionType():
            return tuple(v for t in info.types for v in _enum_values(_unwrap(t)))
    return ()


def _unwrap(info: mi.Type) -> mi.Type:
    while isinstance(info, mi.Metadata):
        info = info.type
    return info


def _field(struct: mi.StructType, name: str) -> mi.Field | None:
    return next((f for f in struct.fields if f.encode_name == name), None)

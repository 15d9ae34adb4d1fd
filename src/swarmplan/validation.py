"""Validation shared by every model of user input (scenario, plan file, study).

A validator raises :class:`FieldError` to name the field it refuses; :func:`one_line`
turns a pydantic ``ValidationError`` into the one line the command line prints, e.g.
``platforms[3].speed_mps: must be > 0``; :func:`check_label` keeps ids and names
printable; :func:`json_ready` makes results (numpy values, non-finite floats) writable
as strict JSON.  Nothing here knows a model's fields.
"""

from __future__ import annotations

import math
import unicodedata

import numpy as np
from pydantic import BaseModel, ValidationError

from .errors import brief

#: Characters of an id or name.
LABEL_MAX = 200


def check_label(v: str) -> str:
    """Ids and names are printed in tables and messages: no control characters (terminal
    escapes, newlines, bidirectional overrides)."""
    for c in v:
        if unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp"):
            raise ValueError(f"must not contain control characters (found {c!r})")
    return v




def not_bool(v):
    """pydantic turns true/false into 1/0; where a number is asked for they are a mistake."""
    if isinstance(v, bool):
        raise ValueError(f"must be a number, not {str(v).lower()}")
    return v


class FieldError(ValueError):
    """Raised inside validators to name a field precisely.

    ``problem`` may hold ``{point}``: the point is then quoted in the user's own
    coordinates when the loader knows them (lon/lat for a geographic scenario), else in
    the local plane's metres.
    """

    def __init__(self, field: str, problem: str, point=None):
        self.field, self.problem, self.point = field, problem, point
        super().__init__(self.render())

    def render(self, point_format=None) -> str:
        if self.point is None:
            return f"{self.field}: {self.problem}"
        where = point_format(self.point) if point_format else str(tuple(float(v) for v in self.point))
        return f"{self.field}: {self.problem.format(point=where)}"


# -- validation errors as one line ----------------------------------------------


#: The tags pydantic puts in a location after a field that holds a union: not what the user wrote.
_TAGS = {"keep_in": ("circle", "polygon"), "keep_out": ("circle", "polygon"), "flow": ("steady_flow", "gridded_flow")}


def _is_tag(loc: tuple, k: int) -> bool:
    """Whether ``loc[k]`` is a union's tag: right after ``keep_in`` or ``flow``, or after an
    index of ``keep_out`` (a domain or key the user named ``polygon`` is not one)."""
    field = loc[k - 1] if k >= 1 and not isinstance(loc[k - 1], int) else loc[k - 2] if k >= 2 else None
    if k >= 1 and isinstance(loc[k - 1], int) and field != "keep_out":
        return False
    return loc[k] in _TAGS.get(field, ())


def _loc(loc: tuple) -> str:
    out = ""
    for k, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        elif part == "[key]" or _is_tag(loc, k):
            continue  # discriminator tag or pydantic's mark of a key: not what the user wrote
        else:
            try:
                part = check_label(str(part)) if len(str(part)) <= LABEL_MAX else brief(part)
            except ValueError:
                part = brief(part)  # a key with control characters: quoted, escaped
            out += f".{part}" if out else part
    return out


_MESSAGES = {
    "greater_than": lambda e: f"must be > {_num(e['ctx']['gt'])}",
    "greater_than_equal": lambda e: f"must be >= {_num(e['ctx']['ge'])}",
    "less_than_equal": lambda e: f"must be <= {_num(e['ctx']['le'])}",
    "string_too_long": lambda e: f"must have at most {e['ctx']['max_length']} characters",
    "missing": lambda e: "is required",
    "extra_forbidden": lambda e: "is not a known field",
    "finite_number": lambda e: "must be a finite number (not NaN or Infinity)",
    "too_short": lambda e: ("must not be empty" if e["ctx"]["min_length"] == 1
                            else f"needs at least {e['ctx']['min_length']} items"),
    "union_tag_invalid": lambda e: f"unknown fence type {e['ctx'].get('tag')!r} (expected 'polygon' or 'circle')",
    "union_tag_not_found": lambda e: "needs a 'type' ('polygon' or 'circle')",
    "int_from_float": lambda e: "must be a whole number",
    "int_parsing": lambda e: _got("a whole number", e),
    "int_type": lambda e: _got("a whole number", e),
    "float_parsing": lambda e: _got("a number", e),
    "float_type": lambda e: _got("a number", e),
    "string_type": lambda e: _got("a string", e),
    "bool_type": lambda e: _got("true or false", e),
    "bool_parsing": lambda e: _got("true or false", e),
    "string_too_short": lambda e: "must not be empty",
    "list_type": lambda e: _got("a list", e),
    "tuple_type": lambda e: _got("a list", e),
    "too_long": lambda e: (f"must have {e['ctx']['max_length']} items, has {e['ctx']['actual_length']}"
                           if e["ctx"].get("field_type") == "Tuple" else
                           f"must have at most {e['ctx']['max_length']:,} items, has {e['ctx']['actual_length']:,}"),
    "dict_type": lambda e: _got("a mapping", e),
    "model_type": lambda e: _got("a mapping", e),
    "model_attributes_type": lambda e: _got("a mapping", e),
    "literal_error": lambda e: _got(e["ctx"]["expected"], e),
}


def _num(x: float) -> str:
    """A limit as people write it: 10,000,000 and 0.001, not 1e+07 and 1.000000e-03."""
    return f"{x:,.0f}" if float(x).is_integer() and abs(x) < 1e12 else f"{x:g}"


def _got(wanted: str, e: dict) -> str:
    """``must be <wanted> (got <what the file has, in JSON/YAML words>)``."""
    v = e["input"]
    if isinstance(v, str):
        got = repr(v) if len(v) <= 40 else "a string"
    elif isinstance(v, int) and not isinstance(v, bool) and abs(v) > 1e308:
        got = "a number too large"
    elif v is None or isinstance(v, bool):
        got = "null" if v is None else str(v).lower()  # JSON/YAML spelling
    else:
        got = {int: "a number", float: "a number", list: "a list", dict: "a mapping"}.get(type(v), type(v).__name__)
    return f"must be {wanted} (got {got})"


def one_line(err: ValidationError, point_format=None, model: type[BaseModel] | None = None) -> str:
    """A pydantic error as one line naming the field: its first error, in the user's words.

    Parameters
    ----------
    err : the error of ``model.model_validate``
    point_format : ``(x, y) metres -> str``, how a :class:`FieldError` quotes its point
    model : the model validated, for "did you mean" hints on unknown keys (None: no hint)
    """
    errors = err.errors(include_url=False)
    e = errors[0]
    if e["type"] == "missing":  # a misspelt key shows up as missing + unknown: name the unknown one
        e = next((x for x in errors if x["type"] == "extra_forbidden" and x["loc"][:-1] == e["loc"][:-1]), e)
    loc = _loc(e["loc"])
    ctx_err = (e.get("ctx") or {}).get("error")
    if isinstance(ctx_err, FieldError):
        return ctx_err.render(point_format)
    fmt = _MESSAGES.get(e["type"])
    msg = fmt(e) if fmt else e["msg"].removeprefix("Value error, ")
    if e["type"] == "extra_forbidden":
        msg += _did_you_mean(model, e["loc"])
    return f"{loc}: {msg}" if loc else msg


def _did_you_mean(model, loc: tuple) -> str:
    """`` (did you mean 'speed_mps'?)`` when an unknown key is close to a known one there."""
    import difflib

    if model is None:
        return ""
    known = _known_keys(model, loc[:-1])
    close = difflib.get_close_matches(str(loc[-1]), sorted(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _known_keys(annotation, path: tuple) -> set[str]:
    """Field names of the models found by following ``path`` (a pydantic error location)
    down the type annotations from ``annotation``; every branch of a union counts."""
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        if not path:
            return set(annotation.model_fields)
        head, rest = path[0], path[1:]
        if head in ("circle", "polygon"):  # a discriminated union's tag
            return _known_keys(annotation, rest)
        field = annotation.model_fields.get(head) if isinstance(head, str) else None
        return _known_keys(field.annotation, rest) if field is not None else set()
    args = typing.get_args(annotation)
    origin = typing.get_origin(annotation)
    if origin in (list, tuple, dict) and path:  # an index or a key of the container
        return _known_keys(args[-1] if args else None, path[1:])
    out: set[str] = set()
    for arg in args:  # Union / Annotated / Optional: any branch may be the one
        if arg is not None:
            out |= _known_keys(arg, path)
    return out


def json_ready(obj):
    """numpy scalars and arrays to Python, non-finite floats to None (JSON has no inf/nan)."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    return obj

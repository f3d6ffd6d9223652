"""Every scenario field with its type, default and documentation, read from the schema's
own source: the comment on a field's line, the comment lines just above it and a string
right below it. The documentation site's field page is generated from this (so it cannot
drift from the code), and a test checks that every field has a doc."""

import ast
import dataclasses as dc
import inspect
import io
import textwrap
import tokenize
import types
import typing
from functools import cache

from cobra_drake.config.schema import ScenarioConfig


@dc.dataclass(frozen=True)
class FieldDoc:
    """One field of the scenario: `path` as written in YAML and `--set` (a list of groups
    is `kicks[]`), its type and default as text, its doc ("" when it has none), and the
    dataclass it belongs to. `group` is the field's dataclass when it is a group."""

    path: str
    type_name: str
    default: str
    doc: str
    owner: type
    group: type | None = None


def _comments(source: str) -> dict[int, str]:
    """Line number (1-based) -> the text of the comment on that line."""
    found = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            found[token.start[0]] = token.string.lstrip("#").strip()
    return found


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The doc of each field of dataclass `cls`: the comment lines just above its
    definition, then the comment on its line(s), then a string just below it."""
    source = textwrap.dedent(inspect.getsource(cls))
    lines = source.splitlines()
    comments = _comments(source)
    body = ast.parse(source).body[0].body
    docs = {}
    for i, node in enumerate(body):
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        parts = []
        above, line = [], node.lineno - 1
        while line >= 1 and lines[line - 1].strip().startswith("#"):
            above.insert(0, comments[line])
            line -= 1
        parts += above
        parts += [comments[n] for n in range(node.lineno, node.end_lineno + 1) if n in comments]
        after = body[i + 1] if i + 1 < len(body) else None
        if (
            isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            parts.append(inspect.cleandoc(after.value.value))
        docs[node.target.id] = " ".join(p for p in parts if p)
    return docs


def type_name(t) -> str:
    """`float`, `list[float]`, `KickConfig`, `TerrainConfig | None`: a field's type as
    written."""
    args = typing.get_args(t)
    if isinstance(t, types.UnionType) or typing.get_origin(t) is typing.Union:
        return " | ".join("None" if a is type(None) else type_name(a) for a in args)
    if args:
        return f"{typing.get_origin(t).__name__}[{', '.join(type_name(a) for a in args)}]"
    return getattr(t, "__name__", str(t))


def _default(f: dc.Field) -> object:
    if f.default is not dc.MISSING:
        return f.default
    if f.default_factory is not dc.MISSING:
        return f.default_factory()
    return dc.MISSING


def show(value) -> str:
    """A default as text, floats to 6 significant digits (0.057, not 0.056999999999999995)."""
    if isinstance(value, float):
        return repr(value) if len(repr(value)) <= 10 else f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return repr(value)


def _element_dataclass(t) -> type | None:
    """The dataclass of `list[SomeConfig]`, else None."""
    args = typing.get_args(t)
    if typing.get_origin(t) is list and args and dc.is_dataclass(args[0]):
        return args[0]
    return None


def _optional_dataclass(t) -> type | None:
    """The dataclass of `SomeConfig | None`, else None."""
    if isinstance(t, types.UnionType) or typing.get_origin(t) is typing.Union:
        found = [a for a in typing.get_args(t) if dc.is_dataclass(a)]
        return found[0] if len(found) == 1 else None
    return None


def class_doc(cls: type) -> str:
    """A dataclass's own docstring, cleaned ("" when it has none: dataclasses otherwise
    get a generated signature as __doc__)."""
    doc = cls.__dict__.get("__doc__") or ""
    return "" if doc.startswith(f"{cls.__name__}(") else inspect.cleandoc(doc)


def scenario_fields(root: type = ScenarioConfig, prefix: str = "") -> list[FieldDoc]:
    """Every field under `root`, depth first in definition order; a group (a dataclass
    field, or a list of them) comes before its own fields and has its class's docstring
    as doc when its line has none."""
    found = []
    docs = field_docs(root)
    for f in dc.fields(root):
        path = f"{prefix}{f.name}"
        group = (
            f.type
            if dc.is_dataclass(f.type)
            else _element_dataclass(f.type) or _optional_dataclass(f.type)
        )
        default = _default(f)
        if group is not None:
            shown = "[]" if isinstance(default, list) and not default else f"({group.__name__})"
            if isinstance(default, list) and default:
                shown = f"{len(default)} x {group.__name__}"
            if default is None:
                shown = "None"
        else:
            shown = show(default)
        doc = docs.get(f.name, "") or (class_doc(group) if group is not None else "")
        found.append(FieldDoc(path, type_name(f.type), shown, doc, root, group))
        if group is not None:
            inner = f"{path}[]." if _element_dataclass(f.type) else f"{path}."
            found += scenario_fields(group, inner)
    return found

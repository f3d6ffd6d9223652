"""Loading scenarios: YAML text -> plain tree -> `--set` overrides -> checked field by
field -> typed dataclasses (`pydrake.common.yaml.yaml_load_typed`) -> validated.

The field-by-field check comes before the typed load so that a typo or a bad value gets
a one-line error naming the field (e.g. `contact.mu_dynamic`), and resolves the presets
("earth"/"moon" for a gravity, `preset:` of the paper's ground law).
"""

import copy
import dataclasses as dc
import math
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from cobra_drake.config.schema import (
    ACTUATOR_PRESETS,
    GRAVITY_PRESETS,
    PAPER_GROUND_PRESETS,
    ActuatorConfig,
    PaperGroundConfig,
    ScenarioConfig,
)
from cobra_drake.errors import ConfigError

# Groups with a `preset:` field: the preset fills every field not given.
PRESETS = {PaperGroundConfig: PAPER_GROUND_PRESETS, ActuatorConfig: ACTUATOR_PRESETS}


def load_scenario(
    path: str | Path | None = None, overrides: typing.Sequence[str] = (), data: str | None = None
) -> ScenarioConfig:
    """Loads a scenario from a YAML file (or `data` string), applies `--set`-style
    overrides ("a.b=value"), checks every field, and returns the typed config."""
    return config_from_tree(read_tree(path, overrides, data))


def read_tree(
    path: str | Path | None = None, overrides: typing.Sequence[str] = (), data: str | None = None
) -> dict:
    """The plain YAML mapping of a scenario file (or `data` string) with `--set`-style
    overrides applied, before any checks; ConfigError if it is not a YAML mapping."""
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"scenario file not found: {path}")
        text = path.read_text()
    else:
        text = data or ""
    try:
        tree = yaml.safe_load(text) or {}
    except yaml.YAMLError as e:
        raise ConfigError(f"{path or 'scenario'}: not valid YAML ({e.problem})") from None
    if not isinstance(tree, dict):
        raise ConfigError(f"{path or 'scenario'}: the top level must be a mapping of fields")
    for item in overrides:
        apply_override(tree, item)
    return tree


def config_from_tree(tree: dict, schema: type = ScenarioConfig):
    """Checks a plain dict against `schema`, then loads it typed and validates it."""
    tree = check_tree(tree, schema)
    config = yaml_load_typed(schema=schema, data=yaml.safe_dump(tree))
    config.validate()
    return config


def dump_scenario(config: ScenarioConfig) -> str:
    """The fully resolved config as YAML (loading it gives the same config)."""
    return yaml_dump_typed(config)


def config_key(config) -> str:
    """A hashable key of a config (its YAML): equal configs, equal keys (for caches)."""
    return yaml_dump_typed(config)


def config_from_key(key: str, schema: type):
    """The config a `config_key` was made from."""
    return yaml_load_typed(schema=schema, data=key)


def apply_override(tree: dict, item: str) -> None:
    """Applies one `--set` item, "a.b.c=value" (value parsed as YAML), to a plain tree
    in place, creating groups on the way."""
    if "=" not in item:
        raise ConfigError(f"--set expects field=value, got '{item}'")
    key, text = item.split("=", 1)
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    set_field(tree, key.strip(), value, what=f"--set {key.strip()}")


def set_field(tree: dict, dotted: str, value, what: str | None = None) -> None:
    """`tree[a][b][c] = value` for the dotted name "a.b.c", creating groups on the way."""
    parts = dotted.split(".")
    node = tree
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{what or dotted}: '{part}' is not a group of fields")
    node[parts[-1]] = value


def with_overrides(tree: dict, overrides: typing.Sequence[str]) -> dict:
    """A copy of `tree` with the `--set` items applied."""
    tree = copy.deepcopy(tree)
    for item in overrides:
        apply_override(tree, item)
    return tree


def check_tree(tree, schema: type, prefix: str = ""):
    """Returns a copy of `tree` with presets resolved; raises ConfigError naming the
    first unknown field or unconvertible value."""
    if not isinstance(tree, dict):
        raise ConfigError(f"{prefix.rstrip('.') or 'scenario'}: expected a mapping of fields")
    fields = {f.name: f for f in dc.fields(schema)}
    hints = typing.get_type_hints(schema)
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if key not in fields:
            raise ConfigError(f"unknown field '{name}' (known here: {', '.join(fields)})")
        out[key] = _check_value(value, hints[key], name)
    return out


def field_type(schema: type, dotted: str):
    """The type of the field `dotted` ("a.b.c") of `schema`; ConfigError if there is none."""
    hint = schema
    for part in dotted.split("."):
        hints = typing.get_type_hints(hint) if dc.is_dataclass(hint) else {}
        if part not in hints:
            raise ConfigError(f"unknown field '{dotted}'")
        hint = hints[part]
    return hint


def _check_value(value, hint, name):
    origin = typing.get_origin(hint)
    if hint in PRESETS and isinstance(value, dict) and "preset" in value:
        presets, preset = PRESETS[hint], value["preset"]
        if preset not in presets:
            raise ConfigError(f"{name}.preset: unknown '{preset}' (presets: {', '.join(presets)})")
        value = {**presets[preset], **value}  # given fields win
    if dc.is_dataclass(hint):
        return check_tree(value, hint, f"{name}.")
    if origin is list:
        (item_hint,) = typing.get_args(hint)
        if not isinstance(value, list):
            raise ConfigError(f"{name}: expected a list, got {value!r}")
        return [_check_value(v, item_hint, f"{name}[{i}]") for i, v in enumerate(value)]
    if hint is float:
        if name.endswith("gravity") and isinstance(value, str):
            if value.lower() not in GRAVITY_PRESETS:
                raise ConfigError(
                    f"{name}: unknown preset '{value}' "
                    f"(presets: {', '.join(GRAVITY_PRESETS)}, or m/s^2)"
                )
            return GRAVITY_PRESETS[value.lower()]
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ConfigError(f"{name}: expected a number, got {value!r}")
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(f"{name}: expected a number, got {value!r}") from None
        if not math.isfinite(number):
            raise ConfigError(f"{name}: must be a finite number, got {value!r}")
        return number
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}: expected a whole number, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, (str, int, float)):
            raise ConfigError(f"{name}: expected text, got {value!r}")
        return str(value)
    return value

"""Base for every options struct: pydantic v2, unknown keys rejected, errors naming the field path."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from skytwin.core.errors import ConfigError

ModelT = TypeVar("ModelT", bound=BaseModel)


class StrictModel(BaseModel):
    """Options struct: frozen, unknown keys forbidden, assignment validated."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def format_validation_error(error: ValidationError, source: str) -> str:
    """One line: the source, then each bad field path, pydantic's reason and the value given."""
    parts = []
    for item in error.errors():
        path = ".".join(str(p) for p in item["loc"]) or "<root>"
        value = item.get("input")
        parts.append(f"{path}: {item['msg']} (got {value!r})")
    return f"{source}: invalid configuration: " + "; ".join(parts)


def validate(model: type[ModelT], data: Any, source: str) -> ModelT:
    """Validate `data` into `model`, turning pydantic's error into a ConfigError naming `source`."""
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, source)) from None


def yaml_error_text(error: yaml.YAMLError) -> str:
    """PyYAML's several-line message as one line: the problem and where (line:column, 1-based)."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    return f"{problem} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else problem


def load_yaml(path: str | Path) -> Any:
    """A YAML file's data; ConfigError naming the file if it cannot be read, is not UTF-8 or not YAML."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read ({error.strerror})") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not UTF-8 text (byte {error.object[error.start]:#04x} at offset "
                          f"{error.start}); save it as UTF-8") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {yaml_error_text(error)}") from None


def _given(data: Any, loc: tuple) -> bool:
    """True if the location path `loc` (pydantic's) starts inside `data`'s keys."""
    if not loc or not isinstance(data, dict) or loc[0] not in data:
        return False
    return len(loc) == 1 or not isinstance(data[loc[0]], dict) or _given(data[loc[0]], loc[1:])


def merge_one_level(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """`data` with `overrides` on top: a mapping given for a mapping updates it, anything else replaces it."""
    out = dict(data)
    for key, value in overrides.items():
        out[key] = {**out[key], **value} if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def validate_merged(model: type[ModelT], data: Any, overrides: dict[str, Any], source: str,
                    overrides_source: str) -> ModelT:
    """Validate `data` (which already holds `overrides` merged in), blaming `overrides_source` for errors
    at a key the overrides gave and `source` for the rest, so a bad `--config` key names that file."""
    try:
        return model.model_validate(data)
    except ValidationError as error:
        theirs = any(_given(overrides, tuple(item["loc"])) for item in error.errors())
        raise ConfigError(format_validation_error(error, overrides_source if theirs else source)) from None


def validate_flags(model: type[ModelT], data: dict[str, Any], flags: dict[str, str]) -> ModelT:
    """Validate options that came from command-line flags; a one-line ConfigError naming the flag and value
    (`flags` maps a field name to its flag, e.g. {"rate_hz": "--rate"})."""
    try:
        return model.model_validate(data)
    except ValidationError as error:
        parts = []
        for item in error.errors():
            field = str(item["loc"][0]) if item["loc"] else "<root>"
            parts.append(f"{flags.get(field, field)} {item.get('input')!r}: {item['msg'].lower()}")
        raise ConfigError("; ".join(parts)) from None


def shipped_names(folder: str) -> list[str]:
    """The YAML files shipped in `skytwin.assets/<folder>`, by name (no suffix)."""
    from importlib import resources

    return sorted(p.name[: -len(".yaml")] for p in (resources.files("skytwin.assets") / folder).iterdir()
                  if p.name.endswith(".yaml"))


def resolve_shipped(name_or_path: str | Path, folder: str, kind: str) -> tuple[Path, bool]:
    """(path, shipped) of a YAML file given by path, or of a file shipped in `skytwin.assets/<folder>` given
    by name; ConfigError naming the `kind` ("scenario", "batch spec", ...) and the known names otherwise."""
    from importlib import resources

    text = str(name_or_path)
    path = Path(text)
    if text.endswith((".yaml", ".yml")) or path.exists():
        return path, False
    resource = resources.files("skytwin.assets") / folder / f"{text}.yaml"
    if not resource.is_file():
        raise ConfigError(f"{kind} {text!r}: no such {kind} (known: {', '.join(shipped_names(folder))}) or file")
    return Path(str(resource)), True


def parse_overrides(items: list[str]) -> dict:
    """`FIELD=VALUE` strings → {field: value}; ConfigError naming the bad item."""
    out = {}
    for item in items:
        field, sep, text = item.partition("=")
        if not sep or not field.strip():
            raise ConfigError(f"--set {item!r}: expected FIELD=VALUE, e.g. jump_sigma=5")
        try:
            out[field.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"--set {item!r}: {text!r} is not a YAML value") from None
    return out

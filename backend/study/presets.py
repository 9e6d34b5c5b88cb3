"""Named render models: the TOML files of the top-level ``presets/`` folder, read by name.

Each preset is a render-model document (``[[component]]`` tables, see
:mod:`backend.model.render`) with a ``name``, a ``description`` and the ``sources`` its numbers
come from. It lives in the study layer because the model package does no file I/O: this module
reads the files (read-only, from the presets folder or a path it is given) and hands the model
layer parsed documents. It never reads a clock.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Final

from backend.model.render import RenderModel, RenderModelError, from_dict

#: The repository's preset library.
PRESETS_DIR: Final = Path(__file__).resolve().parents[2] / "presets"


def preset_names(directory: Path = PRESETS_DIR) -> tuple[str, ...]:
    """The available preset names (file stems), sorted."""
    return tuple(sorted(path.stem for path in directory.glob("*.toml")))


def read_document(path: Path) -> dict[str, Any]:
    """The parsed TOML of a model file; errors name the file."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise RenderModelError(f"cannot read render model {path}: {error.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise RenderModelError(f"{path}: not valid TOML: {error}") from None


def load_model(path: Path) -> RenderModel:
    """A render model from a TOML file; errors name the file, the component and the field."""
    document = read_document(path)
    try:
        return from_dict(document)
    except RenderModelError as error:
        raise RenderModelError(f"{path}: {error}") from None


def load_preset(name: str, directory: Path = PRESETS_DIR) -> RenderModel:
    """The preset called ``name``; an unknown name lists the available ones."""
    names = preset_names(directory)
    if name not in names:
        raise RenderModelError(
            f"unknown preset {name!r} (available: {', '.join(names) or 'none'})"
        )
    return load_model(directory / f"{name}.toml")


def preset_document(name: str, directory: Path = PRESETS_DIR) -> dict[str, Any]:
    """The preset's whole document, with its ``description`` and ``sources``."""
    load_preset(name, directory)
    return read_document(directory / f"{name}.toml")

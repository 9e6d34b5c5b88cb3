"""The compiled control path: the 1 kHz loop's modules as mypyc built them, used only as built.

The modules of :data:`MODULES` (the loop, its update and recorder, the stick-slip step, the
motion estimator, the simulated device) are typed Python, and their source stays the reference.
``scripts/build_compiled.py``, which the set-up runs, compiles them with mypyc (part of the
pinned mypy) into ``build/compiled/``, with a manifest: the Python it was built for, the
extension file of each module, and the SHA-256 of every backend source file the modules
import (mypyc inlines ``Final`` constants and knows other modules' classes, so a change to any
of them matters).

The first import of :mod:`backend` calls :func:`install`. It puts a finder for the compiled
modules on ``sys.meta_path`` only when the manifest is of this Python and every source file it
lists is unchanged, so an edited source runs as source until the next build, never as a stale
build. Otherwise, or with ``CREPITUS_PURE_PYTHON=1`` in the environment, the sources run, and
:func:`status` says why. The two give the same traces to the bit (``tests/test_compiled.py``).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.machinery import ModuleSpec
from pathlib import Path
from types import ModuleType
from typing import Final

ROOT: Final = Path(__file__).resolve().parents[1]
BUILD_DIR: Final = ROOT / "build" / "compiled"
MANIFEST_NAME: Final = "manifest.json"
#: Set to 1 to run the sources even where a current build exists.
PURE_ENV: Final = "CREPITUS_PURE_PYTHON"
#: The manifest's format; a build of another format is not used.
MANIFEST_FORMAT: Final = 1

#: What is compiled: the modules a control tick runs on the simulated device.
MODULES: Final = (
    "backend.model.stick_slip",
    "backend.model.estimator",
    "backend.control.loop",
    "backend.control.update",
    "backend.control.telemetry",
    "backend.control.timing",
    "backend.control.scheduler",
    "backend.control.live",
    "backend.hardware.sim_device",
    "backend.hardware.firmware_board",
)


@dataclass(frozen=True)
class CompiledStatus:
    """Whether this interpreter runs the compiled modules.

    Attributes:
        active: the finder is installed: the modules of :data:`MODULES` load compiled.
        reason: why not (or what build is used), for a person.
        build_dir: the build looked at.
    """

    active: bool
    reason: str
    build_dir: Path


def file_digests(root: Path, relative_paths: Sequence[str]) -> dict[str, str]:
    """SHA-256 (hex) of each file, by its path relative to ``root``; a missing file gives ''."""
    digests: dict[str, str] = {}
    for relative in relative_paths:
        try:
            digests[relative] = hashlib.sha256((root / relative).read_bytes()).hexdigest()
        except FileNotFoundError:
            digests[relative] = ""
    return digests


def check_build(build_dir: Path, root: Path = ROOT) -> tuple[dict[str, Path] | None, str]:
    """The compiled extension file of each module name, if the build in ``build_dir`` is of
    this Python and built from the sources now in ``root``; else None and the reason."""
    try:
        manifest = json.loads((build_dir / MANIFEST_NAME).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, f"not built ({build_dir / MANIFEST_NAME} is missing; run make compiled)"
    except (OSError, ValueError) as exc:
        return None, f"the build's manifest cannot be read ({exc}); run make compiled"
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        return None, "the build's manifest is of another format; run make compiled"
    if manifest.get("python") != sys.version:
        return None, (
            f"built for Python {manifest.get('python')!r}, this is {sys.version!r}; "
            "run make compiled"
        )
    sources = manifest.get("sources")
    modules = manifest.get("modules")
    if not isinstance(sources, dict) or not isinstance(modules, dict) or not sources:
        return None, "the build's manifest lists no sources or modules; run make compiled"
    now = file_digests(root, sorted(sources))
    changed = sorted(path for path, digest in sources.items() if now[path] != digest)
    if changed:
        more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
        shown = ", ".join(changed[:3]) + more
        return None, f"{shown} changed since the build; run make compiled"
    paths = {str(name): build_dir / str(file) for name, file in modules.items()}
    missing = sorted(name for name, path in paths.items() if not path.is_file())
    if missing or not set(MODULES) <= set(paths):
        return None, "the build is incomplete; run make compiled"
    return paths, f"built from this tree, in {build_dir}"


class _BuiltFinder:
    """A ``sys.meta_path`` finder of the modules of one checked build, as their extension
    files."""

    def __init__(self, paths: Mapping[str, Path]) -> None:
        self._paths = dict(paths)

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> ModuleSpec | None:
        file = self._paths.get(fullname)
        if file is None:
            return None
        loader = importlib.machinery.ExtensionFileLoader(fullname, str(file))
        return importlib.util.spec_from_file_location(fullname, file, loader=loader)


_status = CompiledStatus(False, "not checked yet", BUILD_DIR)


def install(build_dir: Path = BUILD_DIR) -> CompiledStatus:
    """Use the build in ``build_dir`` for the rest of this interpreter's imports, if it is
    current (see the module docstring); idempotent. Returns :func:`status`."""
    global _status
    if _status.active:
        return _status
    if os.environ.get(PURE_ENV, "") not in ("", "0"):
        _status = CompiledStatus(False, f"{PURE_ENV} is set: the sources run", build_dir)
        return _status
    already = sorted(name for name in MODULES if name in sys.modules)
    if already:
        _status = CompiledStatus(
            False, f"{', '.join(already)} imported before the build was checked", build_dir
        )
        return _status
    paths, reason = check_build(build_dir)
    if paths is not None:
        sys.meta_path.insert(0, _BuiltFinder(paths))
    _status = CompiledStatus(paths is not None, reason, build_dir)
    return _status


def status() -> CompiledStatus:
    """Whether the compiled modules are in use, and why (or why not)."""
    return _status

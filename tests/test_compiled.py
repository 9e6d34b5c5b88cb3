"""The compiled control path (``backend/compiled.py``): used as built, never stale, and equal
to the sources to the bit."""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from backend import compiled

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str, *args: str, **env: str) -> str:
    """``code`` with ``args`` in a fresh interpreter of this checkout, ``env`` added; stdout."""
    environ = {k: v for k, v in os.environ.items() if k != compiled.PURE_ENV}
    done = subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=ROOT, env={**environ, **env}, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_suite_runs_the_control_path_as_compiled_from_this_tree() -> None:
    state = compiled.status()
    assert state.active, f"the compiled control path is not in use: {state.reason}"
    for name in compiled.MODULES:
        file = Path(importlib.import_module(name).__file__ or "")
        assert file.suffix == ".so" and compiled.BUILD_DIR in file.parents, (name, file)


def test_the_environment_variable_runs_the_sources() -> None:
    out = _run(
        "import backend, backend.control.loop as m; s = backend.compiled.status();"
        "print(s.active, m.__file__, s.reason, sep='|')",
        **{compiled.PURE_ENV: "1"},
    )
    active, file, reason = out.strip().split("|")
    assert active == "False" and file.endswith("backend/control/loop.py")
    assert compiled.PURE_ENV in reason


def _fake_build(tmp_path: Path, digest_of: bytes) -> tuple[Path, Path]:
    """A source root with one file and a build of every module whose manifest lists the
    file with the digest of ``digest_of``."""
    root, build = tmp_path / "root", tmp_path / "build"
    root.mkdir()
    build.mkdir()
    (root / "a.py").write_bytes(b"x = 1\n")
    modules = {}
    for name in compiled.MODULES:
        (build / f"{name}.so").write_bytes(b"")
        modules[name] = f"{name}.so"
    manifest = {
        "format": compiled.MANIFEST_FORMAT,
        "python": sys.version,
        "modules": modules,
        "sources": {"a.py": hashlib.sha256(digest_of).hexdigest()},
    }
    (build / compiled.MANIFEST_NAME).write_text(json.dumps(manifest))
    return root, build


def test_a_build_is_used_only_while_every_source_it_lists_is_unchanged(tmp_path: Path) -> None:
    root, build = _fake_build(tmp_path, b"x = 1\n")
    paths, reason = compiled.check_build(build, root)
    assert paths is not None and set(compiled.MODULES) <= set(paths), reason
    (root / "a.py").write_bytes(b"x = 2\n")
    paths, reason = compiled.check_build(build, root)
    assert paths is None and "a.py changed since the build" in reason
    (root / "a.py").unlink()
    paths, reason = compiled.check_build(build, root)
    assert paths is None and "a.py changed" in reason


def test_a_build_of_another_python_or_incomplete_or_missing_is_not_used(tmp_path: Path) -> None:
    root, build = _fake_build(tmp_path, b"x = 1\n")
    manifest = json.loads((build / compiled.MANIFEST_NAME).read_text())
    (build / f"{compiled.MODULES[0]}.so").unlink()
    assert "incomplete" in compiled.check_build(build, root)[1]
    (build / compiled.MANIFEST_NAME).write_text(json.dumps({**manifest, "python": "3.0.0"}))
    assert "built for Python '3.0.0'" in compiled.check_build(build, root)[1]
    (build / compiled.MANIFEST_NAME).write_text("{not json")
    assert "cannot be read" in compiled.check_build(build, root)[1]
    (build / compiled.MANIFEST_NAME).unlink()
    assert "not built" in compiled.check_build(build, root)[1]


def test_an_edited_source_runs_as_source_and_a_current_build_as_built(tmp_path: Path) -> None:
    """End to end in fresh interpreters: a copy of the real build whose manifest says one
    listed source had other contents is refused (the source runs); the copy as built loads."""
    stale, current = tmp_path / "stale", tmp_path / "current"
    shutil.copytree(compiled.BUILD_DIR, stale)
    shutil.copytree(compiled.BUILD_DIR, current)
    manifest = json.loads((stale / compiled.MANIFEST_NAME).read_text())
    manifest["sources"]["backend/control/loop.py"] = "0" * 64
    (stale / compiled.MANIFEST_NAME).write_text(json.dumps(manifest))
    code = (
        "import os, sys; from pathlib import Path; from backend import compiled; "
        "del os.environ[compiled.PURE_ENV]; s = compiled.install(Path(sys.argv[1])); "
        "import backend.control.loop as m; print(s.active, m.__file__, s.reason, sep='|')"
    )
    for build, active in ((stale, "False"), (current, "True")):
        out = _run(code, str(build), **{compiled.PURE_ENV: "1"})
        got_active, file, reason = out.strip().split("|")
        assert got_active == active, reason
        if active == "True":
            assert build in Path(file).parents
        else:
            assert file.endswith("backend/control/loop.py")
            assert "backend/control/loop.py changed since the build" in reason


@pytest.mark.timeout(300)
def test_the_compiled_control_path_gives_the_sources_traces_to_the_bit(tmp_path: Path) -> None:
    """``benchmarks/trace_parity.py``'s scenarios (host- and device-rendered, two-interval and
    symptom trials, e-stop, host stall, calibration, a full recording), run from the sources
    and then compiled: every trace column, live batch, device exchange and fault identical."""
    saved = tmp_path / "pure.pickle"
    script = str(ROOT / "benchmarks" / "trace_parity.py")
    _run(
        f"import runpy, sys; sys.argv = [{script!r}, '--save', {str(saved)!r}]; "
        f"runpy.run_path({script!r}, run_name='__main__')",
        **{compiled.PURE_ENV: "1"},
    )
    environ = {k: v for k, v in os.environ.items() if k != compiled.PURE_ENV}
    done = subprocess.run(
        [sys.executable, script, "--compare", str(saved)],
        cwd=ROOT, env=environ, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    report = json.loads(done.stdout)
    identical = all(r["identical"] for r in report["scenarios"].values())
    assert done.returncode == 0 and identical, report
    assert len(report["scenarios"]) >= 7
    assert report["compiled"] is True, "the comparison ran the sources, not the build"

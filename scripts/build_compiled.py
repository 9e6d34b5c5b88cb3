"""Build the compiled control path (``backend/compiled.py``) into ``build/compiled/``.

Compiles the modules of ``backend.compiled.MODULES`` with mypyc (part of the pinned mypy; it
needs gcc and the Python headers) and writes the manifest that ``backend.compiled`` checks:
the Python built for, each module's extension file, and the SHA-256 of every backend source
file that importing the modules reads. Nothing is done when the build there is current.
The new build replaces the old one only once it is complete.

    .venv/bin/python scripts/build_compiled.py [--force]

Exit 0 when the build is current; 1, with the compiler's last lines, when it fails (the lab
then runs its sources, as it always can).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from backend import compiled  # noqa: E402

#: Lists, in a pure interpreter, the backend source files importing the modules reads.
_CLOSURE = """
import importlib, json, sys
from pathlib import Path
root = Path(sys.argv[1])
for name in sys.argv[2:]:
    importlib.import_module(name)
files = set()
for module in list(sys.modules.values()):
    file = getattr(module, "__file__", None)
    if file and Path(file).suffix == ".py" and root / "backend" in Path(file).resolve().parents:
        files.add(Path(file).resolve().relative_to(root).as_posix())
print(json.dumps(sorted(files)))
"""


def source_closure() -> list[str]:
    """The backend source files (relative to the root) that importing the modules reads."""
    env = dict(os.environ, **{compiled.PURE_ENV: "1"})
    done = subprocess.run(
        [sys.executable, "-c", _CLOSURE, str(ROOT), *compiled.MODULES],
        cwd=ROOT, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    files: list[str] = json.loads(done.stdout)
    return files


def _module_file(name: str) -> str:
    return name.replace(".", "/") + ".py"


def _compile(out: Path, scratch: Path) -> None:
    """mypyc the modules, their extension files under ``out`` (package layout)."""
    from mypyc.build import mypycify
    from setuptools import setup

    paths = [_module_file(name) for name in compiled.MODULES]
    options = ["--config-file", str(ROOT / "pyproject.toml"), "--cache-dir", str(scratch / "mypy")]
    extensions = mypycify(
        [*options, *paths],
        opt_level="3",
        target_dir=str(scratch / "c"),
    )
    setup(
        name="crepitus-compiled",
        packages=[],
        py_modules=[],
        ext_modules=extensions,
        script_args=[
            "--quiet", "build_ext", "--build-lib", str(out), "--build-temp", str(scratch / "o"),
        ],
    )  # fmt: skip


def _module_files(out: Path) -> dict[str, str]:
    """Each compiled module's extension file, and mypyc's shared library, relative to ``out``."""
    found: dict[str, str] = {}
    for name in compiled.MODULES:
        stem = out / name.replace(".", "/")
        matches = sorted(stem.parent.glob(stem.name + ".*.so"))
        if len(matches) != 1:
            raise RuntimeError(f"mypyc left {len(matches)} extension files for {name}")
        found[name] = matches[0].relative_to(out).as_posix()
    for shared in sorted(out.glob("*__mypyc*.so")):
        found[shared.name.split(".")[0]] = shared.name
    return found


def build(force: bool) -> str:
    """Build if needed; returns what was done."""
    sources = source_closure()
    paths, reason = compiled.check_build(compiled.BUILD_DIR)
    if paths is not None and not force:
        return f"the compiled control path is current ({reason})"
    digests = compiled.file_digests(ROOT, sources)
    compiled.BUILD_DIR.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=compiled.BUILD_DIR.parent) as tmp:
        out, scratch = Path(tmp) / "out", Path(tmp) / "scratch"
        log = io.StringIO()
        old_cwd = Path.cwd()
        os.chdir(ROOT)
        try:
            with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
                _compile(out, scratch)
        except BaseException as exc:
            tail = "\n".join(log.getvalue().splitlines()[-25:])
            raise RuntimeError(f"mypyc failed ({exc!r}):\n{tail}") from exc
        finally:
            os.chdir(old_cwd)
        if compiled.file_digests(ROOT, sources) != digests:
            raise RuntimeError("a source changed during the build; run it again")
        manifest = {
            "format": compiled.MANIFEST_FORMAT,
            "python": sys.version,
            "modules": _module_files(out),
            "sources": digests,
        }
        (out / compiled.MANIFEST_NAME).write_text(json.dumps(manifest, indent=1) + "\n")
        old = Path(tmp) / "old"
        if compiled.BUILD_DIR.exists():
            compiled.BUILD_DIR.rename(old)
        out.rename(compiled.BUILD_DIR)
    count = len(compiled.MODULES)
    return f"built the compiled control path: {count} modules in {compiled.BUILD_DIR}"


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--force", action="store_true", help="build even when current")
    args = parser.parse_args()
    try:
        print(build(args.force))
    except (RuntimeError, subprocess.CalledProcessError, OSError) as exc:
        print(f"build_compiled: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

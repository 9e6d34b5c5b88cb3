"""Regenerate the frontend's API types from the server's OpenAPI schema.

Writes the server's ``app.openapi()`` to a temporary JSON file and runs the pinned
``openapi-typescript`` (``frontend/node_modules/.bin``) on it, into
``frontend/src/api-schema.d.ts``, the file ``frontend/src/api.ts`` takes its types from. Run it
after changing ``backend/api/models.py`` or a route (``cd frontend && npm run gen:api`` does the
same); ``tests/api/test_openapi_types.py`` fails while the checked-in file is stale.

Usage: ``.venv/bin/python scripts/gen_api.py [--out FILE]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FRONTEND = REPO / "frontend"
GENERATOR = FRONTEND / "node_modules" / ".bin" / "openapi-typescript"
TYPES_FILE = FRONTEND / "src" / "api-schema.d.ts"


def openapi_schema() -> dict[str, object]:
    """The lab server's OpenAPI schema (no device is opened: the app is only built)."""
    sys.path.insert(0, str(REPO))
    from backend.api.app import create_app
    from backend.settings import Settings

    with tempfile.TemporaryDirectory() as data:
        settings = Settings(data_dir=Path(data), experimenter_secret=None)
        return create_app(settings).openapi()


def generate(out: Path) -> None:
    """Write the TypeScript types of the current schema to ``out``.

    Raises:
        RuntimeError: when the generator is not installed or fails.
    """
    if not GENERATOR.is_file():
        raise RuntimeError(f"{GENERATOR} is missing: run cd frontend && npm ci")
    with tempfile.TemporaryDirectory() as work:
        schema = Path(work) / "openapi.json"
        schema.write_text(json.dumps(openapi_schema(), indent=2), encoding="utf-8")
        result = subprocess.run(
            [str(GENERATOR), str(schema), "--output", str(out)],
            cwd=FRONTEND,
            capture_output=True,
            text=True,
            timeout=120,
        )
    if result.returncode != 0:
        raise RuntimeError(f"openapi-typescript failed:\n{result.stdout}{result.stderr}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=TYPES_FILE, help="where to write the types")
    args = parser.parse_args()
    generate(args.out.resolve())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

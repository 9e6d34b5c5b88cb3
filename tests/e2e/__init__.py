"""Imported before any test module here: silence fastapi's one third-party import warning."""

import tests.utils.imports  # noqa: F401

"""Import FastAPI and its test client once with a known third-party warning silenced.

fastapi 0.163 imports ``opentelemetry._logs``, which warns that it is deprecated; under
``filterwarnings = error`` that import would fail every API test. Nothing in this project
causes it, so it is silenced here, for that one message only, before anything imports fastapi.
"""

from __future__ import annotations

import warnings

with warnings.catch_warnings():
    warnings.filterwarnings(
        "ignore",
        message=r"The opentelemetry\._logs module is deprecated",
        category=DeprecationWarning,
    )
    import fastapi
    import fastapi.testclient  # noqa: F401

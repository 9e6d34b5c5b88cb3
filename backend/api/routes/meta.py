"""Health (for readiness polling, no login) and who-am-I."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from fastapi import APIRouter

from backend.api.deps import CallerDep, TokensDep
from backend.api.models import Health, WhoAmI

router = APIRouter(prefix="/api", tags=["meta"])


def _version() -> str:
    try:
        return version("crepitus-lab")
    except PackageNotFoundError:
        return "unknown"


@router.get("/health", response_model=Health)
def health() -> Health:
    """Answers as soon as the server, the controller and the store are up."""
    return Health(status="ok", version=_version())


@router.get("/whoami", response_model=WhoAmI)
def whoami(caller: CallerDep, tokens: TokensDep) -> WhoAmI:
    return WhoAmI(
        role=caller.role.value,
        session_id=caller.session_id,
        auth_required=tokens.auth_required,
    )

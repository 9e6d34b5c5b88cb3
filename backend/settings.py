"""Settings of the lab server (``crepitus serve``), one pydantic-settings class.

Never instantiated at import time: the CLI builds one from its flags (and ``CREPITUS_*``
environment variables) and hands it to :func:`backend.api.app.create_app`, which exposes it
through a FastAPI dependency, so tests build their own.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

_REPO = Path(__file__).resolve().parents[1]


def _default_data_dir() -> Path:
    from backend.store.public import default_data_dir

    return default_data_dir()


def is_loopback(host: str) -> bool:
    """True if ``host`` names only this machine (127.0.0.0/8, ::1, ``localhost``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Settings(BaseSettings):
    """Everything ``crepitus serve`` can be told; environment variables use ``CREPITUS_``."""

    model_config = SettingsConfigDict(env_prefix="CREPITUS_", frozen=True, extra="forbid")

    device: str = Field("sim", description="sim, emulator or serial:PORT (a pyserial URL).")
    device_profile: Path | None = Field(
        None, description="Device profile TOML (default: the repository's dummy profile)."
    )
    controller: Literal["thread", "process"] = Field(
        "process",
        description="Run the 1 kHz loop in its own process, off the server's GIL (default), or "
        "in a thread of the server (docs/control.md has the measurements).",
    )
    host: str = Field("127.0.0.1", description="Interface to bind; loopback needs no login.")
    port: Annotated[int, Field(ge=0, le=65535)] = 8000
    data_dir: Path = Field(default_factory=_default_data_dir, description="Data folder.")
    experiments_dir: Path = Field(_REPO / "experiments", description="Experiment TOML files.")
    frontend_dir: Path = Field(_REPO / "frontend" / "dist", description="Built frontend.")
    trial_seconds: Annotated[float, Field(gt=0.0, le=3600.0)] | None = Field(
        None,
        description="Length of a trial in s (default: the experiment's); the server ends the "
        "trial when it runs out.",
    )
    experimenter_secret: str | None = Field(
        None, description="Experimenter login (≥ 16 characters, not guessable); generated at "
        "start if not given."
    )
    require_auth: bool | None = Field(
        None, description="Force login on or off; default: on unless bound to loopback."
    )
    public_url: str | None = Field(
        None, description="Base URL the tablets reach, for pairing links and QR codes."
    )
    pairing_code_ttl_s: Annotated[float, Field(gt=0.0)] = 600.0
    participant_token_ttl_s: Annotated[float, Field(gt=0.0)] = 12 * 3600.0
    pairing_attempts_per_minute: Annotated[int, Field(ge=1)] = 10
    stale_sample_ms: Annotated[float, Field(gt=0.0, le=2000.0)] = Field(
        15.0,
        description="During a trial, no fresh sample from the dummy for this long [ms] means a "
        "zero command and a latched fault.",
    )
    live_rate_hz: Annotated[float, Field(gt=0.0, le=1000.0)] = Field(
        200.0, description="Rate of the decimated live telemetry pushed to browsers, in Hz."
    )
    live_batch: Annotated[int, Field(ge=1, le=100)] = Field(
        2, description="Samples per live batch; batch period = live_batch / live_rate_hz s."
    )
    client_queue_batches: Annotated[int, Field(ge=1)] = Field(
        32, description="Batches a WebSocket client may lag before its oldest are dropped."
    )

    # -- web security (docs/api.md "Security") ------------------------------------------------
    allowed_hosts: tuple[str, ...] = Field(
        (), description="Extra Host names the server answers to, beside the bind address, "
        "localhost and the public URL's host (DNS rebinding guard)."
    )
    trusted_proxy: str | None = Field(
        None, description="Address(es) of a reverse proxy whose X-Forwarded-For is believed; "
        "without it the peer address is the client (rate limits key on it)."
    )
    max_body_bytes: Annotated[int, Field(ge=1024, le=16 * 1024 * 1024)] = Field(
        64 * 1024, description="Largest request body in bytes (larger: 413, never read in full)."
    )

    @field_validator("experimenter_secret")
    @classmethod
    def _strong_secret(cls, value: str | None) -> str | None:
        if value is None:
            return value
        from backend.api.auth import secret_weakness

        weakness = secret_weakness(value)
        if weakness is not None:
            raise ValueError(weakness)
        return value

    @field_validator("device")
    @classmethod
    def _device_spec(cls, value: str) -> str:
        if value in ("sim", "emulator") or (value.startswith("serial:") and len(value) > 7):
            return value
        raise ValueError(f"device must be sim, emulator or serial:PORT, got {value!r}")

    @property
    def auth_required(self) -> bool:
        """Whether requests must carry a token: always when bound beyond loopback."""
        if not is_loopback(self.host):
            return True
        return bool(self.require_auth)

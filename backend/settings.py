"""Settings of the lab server (``crepitus serve``), one pydantic-settings class.

Never instantiated at import time: the CLI builds one from its flags (and ``CREPITUS_*``
environment variables) and hands it to :func:`backend.api.app.create_app`, which exposes it
through a FastAPI dependency, so tests build their own.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import os
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
)

from backend.control.settings import ControlSettings
from backend.hardware import parse_device_spec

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


#: Control settings also accepted under their flat names (``stale_sample_ms=…``,
#: ``CREPITUS_STALE_SAMPLE_MS``), as before they were nested under ``control``.
FLAT_CONTROL_FIELDS = ("stale_sample_ms", "live_rate_hz", "live_batch")


class _FlatControlEnv(PydanticBaseSettingsSource):
    """Reads ``CREPITUS_STALE_SAMPLE_MS``, ``CREPITUS_LIVE_RATE_HZ``, ``CREPITUS_LIVE_BATCH``."""

    def get_field_value(self, field: Any, field_name: str) -> tuple[Any, str, bool]:
        return None, field_name, False

    def __call__(self) -> dict[str, Any]:
        found = {}
        for name in FLAT_CONTROL_FIELDS:
            value = os.environ.get(f"CREPITUS_{name.upper()}")
            if value is not None:
                found[name] = value
        return found


class Settings(BaseSettings):
    """Everything ``crepitus serve`` can be told; environment variables use ``CREPITUS_``.

    The 1 kHz controller's settings are nested under ``control`` (one
    :class:`~backend.control.settings.ControlSettings`, its defaults the only ones):
    ``CREPITUS_CONTROL__RATE_HZ=…`` or, for the three the server always exposed, the flat
    names ``stale_sample_ms``, ``live_rate_hz``, ``live_batch`` (``CREPITUS_STALE_SAMPLE_MS``).
    """

    model_config = SettingsConfigDict(
        env_prefix="CREPITUS_", env_nested_delimiter="__", frozen=True, extra="forbid"
    )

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
    control: ControlSettings = Field(
        default_factory=ControlSettings,
        description="The 1 kHz controller: loop rate, stale-sample limit (15 ms: during a trial "
        "no fresh sample for this long means a zero command and a latched fault), live stream "
        "rate and batch (see ControlSettings).",
    )
    client_queue_batches: Annotated[int, Field(ge=1)] = Field(
        32, description="Batches a WebSocket client may lag before its oldest are dropped."
    )

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        flat = _FlatControlEnv(settings_cls)
        return init_settings, env_settings, flat, dotenv_settings, file_secret_settings

    @model_validator(mode="before")
    @classmethod
    def _nest_flat_control_fields(cls, data: Any) -> Any:
        """Move ``stale_sample_ms``/``live_rate_hz``/``live_batch`` into ``control``."""
        if not isinstance(data, dict) or not any(name in data for name in FLAT_CONTROL_FIELDS):
            return data
        data = dict(data)
        control = data.get("control", {})
        if isinstance(control, ControlSettings):
            control = {f.name: getattr(control, f.name) for f in dataclasses.fields(control)}
        control = dict(control)
        for name in FLAT_CONTROL_FIELDS:
            if name in data:
                control.setdefault(name, data.pop(name))
        data["control"] = control
        return data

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
        parse_device_spec(value)  # the one parser: ValueError names what is accepted
        return value

    @property
    def auth_required(self) -> bool:
        """Whether requests must carry a token: always when bound beyond loopback."""
        if not is_loopback(self.host):
            return True
        return bool(self.require_auth)

"""``crepitus serve``: the lab server (experimenter console, participant tablet, live view)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import ValidationError

from backend.cli import CliError

if TYPE_CHECKING:
    from fastapi import FastAPI

    from backend.settings import Settings

NAME = "serve"
HELP = "Run the lab server: experimenter console, participant rating screen, live telemetry."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--device", default=None, help="sim (default), emulator, or serial:PORT (e.g. "
        "serial:/dev/ttyACM0)"
    )
    parser.add_argument("--profile", type=Path, default=None, help="device profile TOML")
    parser.add_argument(
        "--controller", choices=("thread", "process"), default=None,
        help="run the 1 kHz loop in its own process (default) or in a server thread",
    )
    parser.add_argument(
        "--renderer", choices=("auto", "host"), default=None,
        help="auto (default): render the model on the device whenever its firmware offers it "
        "(immune to host stalls); host: always render in the 1 kHz loop (the reference)",
    )
    parser.add_argument("--host", default=None, help="interface to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=None, help="TCP port (default 8000; 0: any)")
    parser.add_argument("--data", type=Path, default=None, help="data folder (default: per user)")
    parser.add_argument("--experiments", type=Path, default=None, help="experiment files folder")
    parser.add_argument(
        "--trial-seconds", type=float, default=None, help="trial length in s (demos, tests)"
    )
    parser.add_argument(
        "--secret", default=None, help="experimenter secret (default: generated at start)"
    )
    parser.add_argument(
        "--require-auth", action="store_true", help="ask for the secret even on loopback"
    )
    parser.add_argument("--public-url", default=None, help="base URL for pairing links and QR")
    parser.add_argument(
        "--allowed-host", action="append", default=None, metavar="NAME",
        help="another Host name the server answers to (repeatable; DNS rebinding guard)",
    )
    parser.add_argument(
        "--trusted-proxy", default=None, metavar="ADDRS",
        help="reverse proxy address(es) whose X-Forwarded-For/-Proto are believed (default: "
        "none, the peer address is the client)",
    )
    parser.add_argument("--log-level", default="warning", help="uvicorn log level")


def _settings(args: argparse.Namespace) -> Settings:
    from backend.settings import Settings

    given = {
        "device": args.device,
        "controller": args.controller,
        "device_profile": args.profile,
        "host": args.host,
        "port": args.port,
        "data_dir": args.data,
        "experiments_dir": args.experiments,
        "trial_seconds": args.trial_seconds,
        "experimenter_secret": args.secret,
        "require_auth": True if args.require_auth else None,
        "public_url": args.public_url,
        "allowed_hosts": tuple(args.allowed_host) if args.allowed_host else None,
        "trusted_proxy": args.trusted_proxy,
    }
    if args.renderer is not None:
        # Merged with CREPITUS_CONTROL__* from the environment; the flag wins.
        given["control"] = {"renderer": args.renderer}
    try:
        return Settings(**{k: v for k, v in given.items() if v is not None})
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "settings"
        message = str(first["msg"]).removeprefix("Value error, ")
        raise CliError(f"{where}: {message}") from error


def _lan_address() -> str:
    """This machine's address on the network a tablet would use (no packet is sent)."""
    import socket

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("192.0.2.1", 9))  # TEST-NET-1: routing lookup only
        address: str = probe.getsockname()[0]
        return address
    except OSError:
        return "127.0.0.1"
    finally:
        probe.close()


def run(args: argparse.Namespace) -> int:
    from backend.api.app import build_controller, create_app
    from backend.control import ControllerError
    from backend.hardware import ProfileError

    settings = _settings(args)
    # The device is opened and its handshake checked against the profile before serving, so a
    # wrong port or a profile mismatch is one clear line, not a server that starts broken.
    try:
        controller = build_controller(settings)
        controller.start()
    except (OSError, ValueError, ProfileError, ControllerError) as error:
        raise CliError(f"device {settings.device}: {error}") from error
    try:
        return _serve(args, settings, create_app(settings, controller=controller))
    finally:
        controller.stop()


def _serve(args: argparse.Namespace, settings: Settings, app: FastAPI) -> int:
    import socket

    import uvicorn

    # Bind the socket here so that --port 0 can print the real port before serving.
    family = socket.AF_INET6 if ":" in settings.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((settings.host, settings.port))
    except OSError as error:
        raise CliError(f"cannot bind {settings.host}:{settings.port}: {error.strerror}") from error
    port = sock.getsockname()[1]
    shown = _lan_address() if settings.host in ("0.0.0.0", "::") else settings.host
    base = (settings.public_url or f"http://{shown}:{port}").rstrip("/")
    key = f"#key={app.state.experimenter_secret}" if settings.auth_required else ""
    print(
        f"crepitus serve: device {settings.device}, renderer {settings.control.renderer}, "
        f"data {settings.data_dir}",
        flush=True,
    )
    from backend import compiled

    path = compiled.status()
    print(f"  control path: {'compiled' if path.active else 'sources'} ({path.reason})")
    print(f"  experimenter console: {base}/{key}", flush=True)
    print(f"  participant tablet:   {base}/participant  (pair with the code on the console)")
    if settings.auth_required:
        print(f"  experimenter secret:  {app.state.experimenter_secret}")
    print(f"  API docs:             {base}/docs", flush=True)
    sys.stdout.flush()
    from backend.api.security import install_log_redaction

    # Proxy headers (X-Forwarded-For) only from a configured proxy: otherwise any client could
    # claim any address and walk around the per-client pairing limit.
    proxied = settings.trusted_proxy is not None
    config = uvicorn.Config(
        app,
        log_level=args.log_level,
        ws="websockets-sansio",
        lifespan="on",
        proxy_headers=proxied,
        forwarded_allow_ips=settings.trusted_proxy if proxied else None,
    )
    install_log_redaction()  # after Config: it configures uvicorn's loggers
    server = uvicorn.Server(config)
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    return 0

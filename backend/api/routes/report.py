"""The analysis report of everything in the data folder (``crepitus analyze``), on demand.

The analysis runs in a separate, niced process so that its CPU load (statsmodels, bootstrap,
figures) cannot hold the GIL of the server or the control loop; it is refused while a trial
runs. The report's files are served to the experimenter only: they name parameters.
"""

from __future__ import annotations

import asyncio
import os
import sys
import time
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

from backend.api.deps import DownloadDep, ExperimenterDep, RuntimeDep, SettingsDep
from backend.api.models import ReportOut
from backend.study.errors import InvalidTransition, NotFound

router = APIRouter(prefix="/api/report", tags=["report"])

REPORT_TIMEOUT_S = 600.0


class ReportFailed(Exception):
    """The data cannot make a report yet (no usable ratings, too few, timeout): 409."""


def report_dir(data_dir: Path) -> Path:
    return data_dir / "report"


def _lower_priority() -> None:  # runs in the child before exec
    os.nice(10)


@router.post("", response_model=ReportOut, status_code=201)
async def make_report(
    runtime: RuntimeDep, settings: SettingsDep, _: ExperimenterDep
) -> ReportOut:
    """Analyse every rated trial in the data folder and write the HTML report."""
    if runtime.active is not None:
        raise InvalidTransition("a trial is running; make the report between trials or after")
    out = report_dir(settings.data_dir)
    started = time.monotonic()
    process = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "backend.cli", "analyze", str(settings.data_dir), "--out", str(out),
        stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.PIPE,
        preexec_fn=_lower_priority,
    )  # fmt: skip
    try:
        _stdout, stderr = await asyncio.wait_for(process.communicate(), REPORT_TIMEOUT_S)
    except TimeoutError:
        process.kill()
        await process.wait()
        raise ReportFailed(f"the analysis took longer than {REPORT_TIMEOUT_S:.0f} s") from None
    if process.returncode != 0:
        lines = stderr.decode(errors="replace").strip().splitlines()
        message = lines[-1] if lines else f"crepitus analyze exited with {process.returncode}"
        raise ReportFailed(f"no report: {message.removeprefix('crepitus analyze: error: ')}")
    return ReportOut(
        url="/api/report/report.html", seconds=round(time.monotonic() - started, 2)
    )


@router.get("/{path:path}", response_class=FileResponse, include_in_schema=False)
async def report_file(path: str, settings: SettingsDep, _: DownloadDep) -> FileResponse:
    """A file of the last report (``report.html``, its figures and tables); header or
    ``?ticket=``. A path with a NUL byte, outside the report folder or too long is a 404."""
    missing = NotFound(f"no report file {path[:200]!r}; make the report first (POST /api/report)")
    if "\x00" in path:
        raise missing
    root = report_dir(settings.data_dir).resolve()
    try:
        target = (root / path).resolve()
        found = target.is_relative_to(root) and target.is_file()
    except (OSError, ValueError):  # ENAMETOOLONG, ELOOP, …
        found = False
    if not found:
        raise missing
    return FileResponse(target)

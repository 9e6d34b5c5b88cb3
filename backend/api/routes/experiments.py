"""The experiment files a session can be created from, the invalid ones with their error.

A file is invalid if it does not parse or validate (docs/experiments.md), if its design is too
large, or if it asks for more torque than the device profile allows (:mod:`backend.api.limits`).
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from fastapi import APIRouter, Request

from backend.api.deps import ExperimenterDep, ServiceDep
from backend.api.limits import torque_problem
from backend.api.models import ExperimentOut
from backend.store.service import SessionService
from backend.study.adaptive.lab import is_adaptive_file

router = APIRouter(prefix="/api/experiments", tags=["experiments"])


def experiment_list(service: SessionService, torque_limit_nm: float) -> list[ExperimentOut]:
    """Every experiment file, valid or not: grid designs then adaptive ones, each sorted by
    name (runs file I/O: a worker thread)."""
    out = []
    adaptive: set[str] = set()  # names of the adaptive design files
    for s in service.list_experiments():
        if s.kind != "grid":
            adaptive.add(s.name)
        problem = torque_problem(s, torque_limit_nm)
        out.append(
            ExperimentOut(
                name=s.name,
                valid=problem is None,
                error=None if problem is None else f"{s.source}: {problem}",
                version=s.version,
                title=s.title,
                description=s.description,
                trial_count=s.planned_trials,
                sets=s.sets,
                trial_seconds=s.trial_seconds,
            )
        )
    for source, message in service.experiment_errors().items():
        if is_adaptive_file(Path(source)):
            adaptive.add(Path(source).stem)
        out.append(
            ExperimentOut(
                name=Path(source).stem,
                valid=False,
                error=message,
                version=None,
                title=None,
                description=None,
                trial_count=None,
                sets=None,
                trial_seconds=None,
            )
        )
    # Grid designs first (the console preselects the first: the paper's), then adaptive ones.
    return sorted(out, key=lambda e: (e.name in adaptive, e.name, not e.valid))


@router.get("", response_model=list[ExperimentOut])
async def list_experiments(
    request: Request, service: ServiceDep, _: ExperimenterDep
) -> list[ExperimentOut]:
    """Valid experiments (``valid: true``) and invalid files with their ``error``."""
    limit: float = request.app.state.torque_limit_nm
    return await asyncio.to_thread(experiment_list, service, limit)

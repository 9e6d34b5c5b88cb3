"""The experiment files a session can be created from."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter

from backend.api.deps import ExperimenterDep, ServiceDep
from backend.api.models import ExperimentOut

router = APIRouter(prefix="/api/experiments", tags=["experiments"])


@router.get("", response_model=list[ExperimentOut])
async def list_experiments(service: ServiceDep, _: ExperimenterDep) -> list[ExperimentOut]:
    summaries = await asyncio.to_thread(service.list_experiments)
    return [
        ExperimentOut(
            name=s.name,
            version=s.version,
            title=s.title,
            description=s.description,
            trial_count=s.planned_trials,
            sets=s.sets,
            trial_seconds=s.trial_seconds,
        )
        for s in summaries
    ]

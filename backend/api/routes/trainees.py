"""The instructor's Trainees page (issue 13): per trainee accuracy per symptom with its interval,
confusion matrices, weighted kappa, time per case and the learning curve, and the class's most
confused cases, computed by :mod:`analysis.training.trainees` from the store's answers."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter

from backend.api.deps import ExperimenterDep, RuntimeDep
from backend.api.training_models import TraineesOut

router = APIRouter(prefix="/api/trainees", tags=["training"])


@router.get("", response_model=TraineesOut)
async def trainees(runtime: RuntimeDep, _: ExperimenterDep) -> TraineesOut:
    """Every trainee's practice and exam answers in the data folder, analysed."""
    # imported here: scipy and pandas take a second, which the server's start-up should not
    # wait for (the app imports it in the background as it starts)
    from analysis.training.trainees import class_view

    view = await asyncio.to_thread(class_view, runtime.service.db_path)
    return TraineesOut.model_validate(
        {"n_answers": view.n_answers, "trainees": view.trainees, "cases": view.cases}
    )

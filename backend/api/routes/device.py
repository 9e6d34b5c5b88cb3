"""The device panel and the e-stop."""

from __future__ import annotations

from collections.abc import Mapping

from fastapi import APIRouter

from backend.api.deps import ExperimenterDep, RuntimeDep, ViewerDep
from backend.api.models import ClearEstopIn, DeviceStatusOut, TrialQualityOut
from backend.api.runtime import LabRuntime

router = APIRouter(prefix="/api/device", tags=["device"])


def device_status(runtime: LabRuntime) -> DeviceStatusOut:
    s = runtime.controller.status()
    return DeviceStatusOut(
        device_kind=s.device_kind,
        connected=s.connected,
        running=s.running,
        torque_enabled=s.torque_enabled,
        estopped=s.estopped,
        faults=list(s.faults),
        loop_rate_hz=s.loop_rate_hz,
        lateness_p50_ms=s.lateness_p50_ms,
        lateness_p99_ms=s.lateness_p99_ms,
        lateness_max_ms=s.lateness_max_ms,
        overruns=s.overruns,
        in_trial=runtime.active is not None,
        renderer=s.renderer,
        render_rate_hz=s.render_rate_hz,
        link_bad_frames=s.link_bad_frames,
        link_crc_errors=s.link_crc_errors,
        last_trial_quality=_quality_out(s.last_trial_quality),
    )


def _quality_out(quality: Mapping[str, float] | None) -> TrialQualityOut | None:
    """The controller's quality mapping (counts as floats, degraded 1/0) as the API model."""
    if quality is None:
        return None
    counts = ("ticks", "bad_frames", "crc_errors", "saturated_ticks")
    return TrialQualityOut(
        **{name: int(quality[name]) for name in counts},
        new_sample_fraction=quality["new_sample_fraction"],
        longest_gap_ms=quality["longest_gap_ms"],
        degraded=quality["degraded"] >= 0.5,
    )


@router.get("", response_model=DeviceStatusOut)
def get_device(runtime: RuntimeDep, _: ViewerDep) -> DeviceStatusOut:
    return device_status(runtime)


@router.post("/estop", response_model=DeviceStatusOut)
async def estop(runtime: RuntimeDep, _: ExperimenterDep) -> DeviceStatusOut:
    """Latch the e-stop: torque to zero at once; a running trial is interrupted."""
    runtime.controller.estop()  # first, before anything that could wait
    await runtime.interrupt_active("e-stop pressed by the experimenter")
    return device_status(runtime)


@router.post("/estop/clear", response_model=DeviceStatusOut)
def clear_estop(body: ClearEstopIn, runtime: RuntimeDep, _: ExperimenterDep) -> DeviceStatusOut:
    """Release the e-stop latch (``{"confirm": true}``). Torque stays zero until a trial starts."""
    runtime.controller.clear_estop()
    return device_status(runtime)


@router.post("/faults/clear", response_model=DeviceStatusOut)
def clear_faults(runtime: RuntimeDep, _: ExperimenterDep) -> DeviceStatusOut:
    runtime.controller.clear_faults()
    return device_status(runtime)

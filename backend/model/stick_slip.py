"""The stick-slip crepitus model (paper section 3.2, eqs. 1–8), stepped exactly.

An imaginary object of inertia J [kg·m²] hangs on a rotary spring k_r [N·m/rad] and rubs on the
knee shaft. θ [rad] is the object's angle (the spring's deflection), φ [rad] the shaft's (the
knee's). While the two **stick**, θ moves with φ and the trainee feels the spring torque
T = k_r·θ (eq. 1), bounded by the maximum static friction T_smax [N·m]. The stick breaks when
J·θ̈ + k_r·θ reaches ±T_smax (eq. 3); during the **slip** the trainee feels the kinetic friction
T = sign(φ̇ − θ̇)·T_k (eq. 2) and the object swings as a harmonic oscillator of frequency
ω = √(k_r/J) under a constant friction (eqs. 5–8), which is integrated in closed form. The slip
ends at the instant the relative velocity φ̇ − θ̇ returns to zero (eq. 4); that instant is found
inside the step, so a slip can end, a stick begin and even break again within one period.

Sign convention: the presented torque T is the friction torque the object exerts back on the
shaft; positive T opposes positive shaft motion, so the joint torque the motor applies is −T.

Within one step the shaft's angle is taken as linear between the previous and the new sample
and its velocity as changing at the given acceleration estimate. With the shaft at constant
velocity both are exact, so the stick/slip cycle matches the closed form for any dt
(see ``docs/model.md``). The stick state is a phase, not a zero-velocity test, so there is no
chattering at zero relative velocity.

Everything here is pure: no I/O and no clock; the period dt [s] is passed in. Not thread-bound:
states are immutable and may be shared.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import IntEnum
from typing import NamedTuple

from backend.model.params import StickSlipParams

#: Most phase transitions handled inside one step; a bound on work for absurd periods.
MAX_TRANSITIONS_PER_STEP = 512
_ROOT_ITERATIONS = 60


class Phase(IntEnum):
    """Contact phase between the imaginary object and the shaft."""

    SLIP = 0
    STICK = 1


class StickSlipState(NamedTuple):
    """The model's state at one instant.

    Attributes:
        theta: θ, the object's angle from the spring's rest [rad].
        theta_dot: θ̇, the object's angular velocity [rad/s].
        phase: stick or slip.
        slip_direction: s = sign(φ̇ − θ̇) while slipping (+1 or −1); 0 while sticking.
        phi: φ, the shaft angle at this instant [rad] (the stick phase advances θ by Δφ).
        phi_dot: φ̇, the shaft velocity at this instant [rad/s].
    """

    theta: float
    theta_dot: float
    phase: Phase
    slip_direction: int
    phi: float
    phi_dot: float


_STICK = Phase.STICK
_SLIP = Phase.SLIP
_INF = math.inf
# States are built as the tuples they are: the NamedTuple's constructor is a Python call.
_new_tuple = tuple.__new__


class PhaseEvent(NamedTuple):
    """A phase change inside a step: ``offset`` [s] after the step's start, into ``phase``."""

    offset: float
    phase: Phase


def initial_state(phi: float = 0.0, phi_dot: float = 0.0) -> StickSlipState:
    """Stuck, spring relaxed (θ = 0, so T = 0), at shaft angle φ [rad] and velocity φ̇ [rad/s]."""
    return StickSlipState(0.0, phi_dot, Phase.STICK, 0, phi, phi_dot)


def presented_torque(params: StickSlipParams, state: StickSlipState) -> float:
    """T [N·m] for a state: eq. 1 (k_r·θ, within ±T_smax) sticking, eq. 2 (s·T_k) slipping."""
    if state[2] is _SLIP:
        return state[3] * params.kinetic_torque
    torque = params.rotary_stiffness * state[0]
    limit = params.max_static_torque
    # k_r·θ alone can pass T_smax only when the inertial term J·θ̈ of eq. 3 opposes it.
    return limit if torque > limit else -limit if torque < -limit else torque


def step(
    params: StickSlipParams,
    state: StickSlipState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[StickSlipState, float]:
    """Advance the model by one period.

    Args:
        params: J, k_r, T_k, T_smax.
        state: the state at the start of the period.
        phi: φ, shaft angle at the end of the period [rad].
        phi_dot: φ̇, shaft velocity at the end of the period [rad/s].
        phi_ddot: φ̈, shaft acceleration estimate over the period [rad/s²]; it is θ̈ in eq. 3's
            inertial term J·θ̈ while sticking.
        dt: the measured period [s], > 0. Any value works; long periods are handled exactly.

    Returns:
        The state at the end of the period and the torque T [N·m] presented there.
    """
    # _advance's first case (stuck through the whole step) and eq. 1, written out here: the
    # same operations, without the two calls (the 1 kHz loop steps this every tick).
    if state[2] is _STICK and 0.0 < dt < _INF:
        theta_end = state[0] + (phi - state[4])
        k_r = params.rotary_stiffness
        friction_end = k_r * theta_end + params.inertia * phi_ddot
        limit = params.max_static_torque
        if -limit < friction_end < limit:
            torque = k_r * theta_end
            torque = limit if torque > limit else -limit if torque < -limit else torque
            return _new_tuple(StickSlipState, (theta_end, phi_dot, _STICK, 0, phi, phi_dot)), torque
    elif state[2] is _SLIP and 0.0 < dt < _INF:
        # _advance's slip case at τ = 0 when the slip plainly goes on through the step (not at
        # its onset: g0 above the tolerance), eqs. 7–8 and eq. 2, the same operations.
        k_r = params.rotary_stiffness
        direction, v_obj0 = state[3], state[1]
        omega = math.sqrt(k_r / params.inertia)
        offset = direction * params.kinetic_torque / k_r
        x0 = state[0] - offset
        v_shaft0 = state[5] + phi_ddot * 0.0
        g0 = direction * (v_shaft0 - v_obj0)
        if g0 > 1e-12 * (abs(v_shaft0) + abs(v_obj0) + 1.0) and dt <= (math.pi / 4.0) / omega:
            s = math.sin(omega * dt)
            c = math.cos(omega * dt)
            if direction * (v_shaft0 + phi_ddot * dt + x0 * omega * s - v_obj0 * c) > 0.0:
                theta = offset + x0 * c + (v_obj0 / omega) * s
                theta_dot = -x0 * omega * s + v_obj0 * c
                new = (theta, theta_dot, _SLIP, direction, phi, phi_dot)
                return _new_tuple(StickSlipState, new), direction * params.kinetic_torque
    new_state = _advance(params, state, phi, phi_dot, phi_ddot, dt, None)
    if new_state[2] is _SLIP:  # eq. 2, as presented_torque gives it
        return new_state, new_state[3] * params.kinetic_torque
    return new_state, presented_torque(params, new_state)


def step_with_events(
    params: StickSlipParams,
    state: StickSlipState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
) -> tuple[StickSlipState, float, list[PhaseEvent]]:
    """As :func:`step`, also returning every phase change inside the period with its offset."""
    events: list[PhaseEvent] = []
    new_state = _advance(params, state, phi, phi_dot, phi_ddot, dt, events)
    return new_state, presented_torque(params, new_state), events


def _advance(
    params: StickSlipParams,
    state: StickSlipState,
    phi: float,
    phi_dot: float,
    phi_ddot: float,
    dt: float,
    events: list[PhaseEvent] | None,
) -> StickSlipState:
    if not 0.0 < dt < _INF:
        raise ValueError(f"dt must be a finite period > 0 s, got {dt!r}")
    # (The state's fields by index, and states built as tuples: the 1 kHz loop's path.)
    k_r = params.rotary_stiffness
    if state[2] is _STICK:  # fast path: stays stuck through the whole step
        theta_end = state[0] + (phi - state[4])
        friction_end = k_r * theta_end + params.inertia * phi_ddot
        if -params.max_static_torque < friction_end < params.max_static_torque:
            return _new_tuple(StickSlipState, (theta_end, phi_dot, _STICK, 0, phi, phi_dot))
    inertia = params.inertia
    t_smax = params.max_static_torque
    t_k = params.kinetic_torque
    inertial = inertia * phi_ddot
    theta, theta_dot, phase, direction, phi0, v0 = state
    dphi_rate = (phi - phi0) / dt  # shaft angle linear inside the step [rad/s]
    tau = 0.0  # time into the step [s]
    onset = False  # the current slip segment began at zero relative velocity

    for _ in range(MAX_TRANSITIONS_PER_STEP):
        if phase is _STICK:
            theta_end = theta + dphi_rate * (dt - tau)
            friction_end = k_r * theta_end + inertial
            if -t_smax < friction_end < t_smax:
                return _new_tuple(StickSlipState, (theta_end, phi_dot, _STICK, 0, phi, phi_dot))
            # Eq. 3 reached inside the step: find the instant, linear in τ.
            direction = 1 if friction_end > 0.0 else -1
            friction_start = k_r * theta + inertial
            threshold = direction * t_smax
            if direction * friction_start >= t_smax:
                crossing = tau
            else:
                fraction = (threshold - friction_start) / (friction_end - friction_start)
                crossing = tau + fraction * (dt - tau)
            tau = crossing
            theta = (threshold - inertial) / k_r  # eq. 6
            theta_dot = v0 + phi_ddot * tau  # eq. 5
            phase = _SLIP
            onset = True
            if events is not None:
                events.append(PhaseEvent(tau, _SLIP))
            continue

        # Slip: x = θ − s·T_k/k_r is a free harmonic oscillator (eqs. 7–8).
        omega = math.sqrt(k_r / inertia)
        offset = direction * t_k / k_r
        x0 = theta - offset
        v_obj0 = theta_dot
        v_shaft0 = v0 + phi_ddot * tau
        span = dt - tau
        # _slip_end's first tests written out, for the common case at 1 kHz (the slip goes on
        # through the step), with the sine and cosine at the step's end shared with θ.
        g0 = direction * (v_shaft0 - v_obj0)
        starts = onset or (
            abs(g0) <= 1e-12 * (abs(v_shaft0) + abs(v_obj0) + 1.0)
            and direction * (phi_ddot + x0 * omega * omega) > 0.0
        )
        if not starts and g0 <= 0.0:
            end: float | None = 0.0
        else:
            if span <= (math.pi / 4.0) / omega:
                s = math.sin(omega * span)
                c = math.cos(omega * span)
                g_span = direction * (v_shaft0 + phi_ddot * span + x0 * omega * s - v_obj0 * c)
                if g_span - (g0 if starts else 0.0) > 0.0:
                    theta = offset + x0 * c + (v_obj0 / omega) * s
                    theta_dot = -x0 * omega * s + v_obj0 * c
                    return _new_tuple(
                        StickSlipState, (theta, theta_dot, _SLIP, direction, phi, phi_dot)
                    )
            end = _slip_end(omega, x0, v_obj0, v_shaft0, phi_ddot, direction, span, onset)
        if end is None:
            c = math.cos(omega * span)
            s = math.sin(omega * span)
            theta = offset + x0 * c + (v_obj0 / omega) * s
            theta_dot = -x0 * omega * s + v_obj0 * c
            return _new_tuple(StickSlipState, (theta, theta_dot, _SLIP, direction, phi, phi_dot))
        c = math.cos(omega * end)
        s = math.sin(omega * end)
        theta = offset + x0 * c + (v_obj0 / omega) * s
        tau += end
        theta_dot = v0 + phi_ddot * tau  # eq. 4: the object has caught the shaft
        phase = _STICK
        direction = 0
        onset = False
        if events is not None:
            events.append(PhaseEvent(tau, _STICK))
        if tau >= dt:
            return _new_tuple(StickSlipState, (theta, phi_dot, _STICK, 0, phi, phi_dot))
    # Unreachable for physical parameters; stop safely in the slip phase (T = ±T_k).
    return StickSlipState(theta, theta_dot, phase, direction or 1, phi, phi_dot)


def _slip_end(
    omega: float,
    x0: float,
    v_obj0: float,
    v_shaft0: float,
    shaft_accel: float,
    direction: int,
    span: float,
    onset: bool,
) -> float | None:
    """First time in (0, span] [s] at which s·(φ̇ − θ̇) falls to zero, or None.

    g(τ) = s·(φ̇(τ) − θ̇(τ)) with θ̇ the oscillator's velocity and φ̇ linear in τ. A segment that
    starts at the onset of slip has g(0) = 0 and g'(0) = (T_smax − T_k)/J > 0, so g(τ)/τ is
    searched instead, which has the same roots for τ > 0 and no root at 0.
    """

    g0 = direction * (v_shaft0 - v_obj0)
    slope0 = direction * (shaft_accel + x0 * omega * omega)
    if not onset:
        # A slip that began at the very end of the last step still has zero relative velocity.
        onset = abs(g0) <= 1e-12 * (abs(v_shaft0) + abs(v_obj0) + 1.0) and slope0 > 0.0
        if not onset and g0 <= 0.0:
            return 0.0
    chunk = (math.pi / 4.0) / omega
    if span <= chunk:  # the common case at 1 kHz: does the slip go on through this step?
        g_span = direction * (
            v_shaft0
            + shaft_accel * span
            + x0 * omega * math.sin(omega * span)
            - v_obj0 * math.cos(omega * span)
        )
        if g_span - (g0 if onset else 0.0) > 0.0:
            return None

    def raw(t: float) -> float:
        return direction * (
            v_shaft0
            + shaft_accel * t
            + x0 * omega * math.sin(omega * t)
            - v_obj0 * math.cos(omega * t)
        )

    def gap(t: float) -> float:
        if not onset:
            return raw(t)
        if t <= 0.0:
            return slope0 if slope0 > 0.0 else 1e-300
        return (raw(t) - g0) / t

    # Scan in eighths of the object's period; within one the gap has at most one extremum.
    lo = 0.0
    g_lo = gap(lo)
    while lo < span:
        hi = min(lo + chunk, span)
        g_hi = gap(hi)
        if g_hi <= 0.0:
            return _illinois(gap, lo, hi, g_lo, g_hi)
        lo, g_lo = hi, g_hi
    return None


def _illinois(f: Callable[[float], float], lo: float, hi: float, f_lo: float, f_hi: float) -> float:
    """Root of f in [lo, hi] with f(lo) > 0 ≥ f(hi): regula falsi, Illinois variant."""
    if f_hi == 0.0:
        return hi
    side = 0
    for _ in range(_ROOT_ITERATIONS):
        mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        if f_mid > 0.0:
            lo, f_lo = mid, f_mid
            if side == 1:
                f_hi *= 0.5
            side = 1
        else:
            hi, f_hi = mid, f_mid
            if side == -1:
                f_lo *= 0.5
            side = -1
            if f_mid == 0.0:
                break
        if hi - lo <= 1e-15 + 1e-13 * hi:
            break
    return hi

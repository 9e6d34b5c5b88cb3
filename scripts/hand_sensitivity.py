"""Draw docs/figures/hand_sensitivity.png: how the virtual hand's impedance shapes the crepitus.

For hand stiffnesses from 3 to 50 N·m/rad (damping 0.1 s × stiffness, the ratio of the
default), the paper's best crepitus is rendered through the whole simulated dummy
(``backend.model.simulation.simulate`` with a ``VirtualHand``) for 6 s at 1 kHz, and two
numbers are taken after a 2 s settling time (three, printed):

* the knee's velocity modulation: RMS of φ̇ minus its 0.1 s moving average (the stick-slip
  ripple, without the slow tracking lag) over RMS of φ̇_ref [1], what the paper's Figs. 6 and 9
  show as velocity dips during each stick;
* the tracking deviation: RMS of (φ̇ − φ̇_ref) over RMS of φ̇_ref [1], the slow lag of the knee
  behind the hand's intention under the crepitus' mean resistance;
* the stick phases per second.

The left panel also shows one second of velocity at the old (30 N·m/rad) and the new default
(12 N·m/rad). Run: ``.venv/bin/python scripts/hand_sensitivity.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from backend.model.drive import HAND_STIFFNESS, Sinusoid, VirtualHand  # noqa: E402
from backend.model.params import PAPER_BEST  # noqa: E402
from backend.model.simulation import Trace, simulate  # noqa: E402

OUT = ROOT / "docs" / "figures" / "hand_sensitivity.png"
STIFFNESSES = (3.0, 5.0, 8.0, 12.0, 20.0, 30.0, 50.0)
REFERENCE = Sinusoid(amplitude=0.5, frequency=0.5, center=0.6)
SETTLE = 2.0


def run(stiffness: float) -> tuple[Trace, VirtualHand]:
    hand = VirtualHand(reference=REFERENCE, stiffness=stiffness, damping=0.1 * stiffness)
    return simulate(PAPER_BEST, hand, duration=6.0, dt=1e-3), hand


def ripple(velocity: np.ndarray) -> np.ndarray:
    """φ̇ minus its centred 0.1 s (101-sample) moving average [rad/s]."""
    kernel = np.ones(101) / 101
    return np.asarray(velocity - np.convolve(velocity, kernel, mode="same"))


def measures(trace: Trace, hand: VirtualHand) -> tuple[float, float, float]:
    t = trace.columns["t"]
    keep = t > SETTLE
    reference = np.array([hand.reference.kinematics(x)[1] for x in t[keep]])
    velocity = trace.columns["phi_dot"][keep]
    scale = float(np.sqrt(np.mean(reference**2)))
    wiggle = ripple(trace.columns["phi_dot"])[keep][60:-60]
    modulation = float(np.sqrt(np.mean(wiggle**2))) / scale
    deviation = float(np.sqrt(np.mean((velocity - reference) ** 2))) / scale
    sticks = sum(1 for time, phase in trace.events if phase == 1 and time > SETTLE)
    return modulation, deviation, sticks / (t[-1] - SETTLE)


def main() -> None:
    results = {k: run(k) for k in STIFFNESSES}
    rows = {k: measures(*results[k]) for k in STIFFNESSES}
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for stiffness, style in ((30.0, "0.6"), (HAND_STIFFNESS, "C0")):
        trace, _ = results[stiffness]
        t = trace.columns["t"]
        window = (t >= 3.3) & (t < 3.7)
        left.plot(t[window], ripple(trace.columns["phi_dot"])[window], color=style,
                  label=f"hand {stiffness:g} N·m/rad")
    left.set(xlabel="t [s]", ylabel="φ̇ ripple (minus 0.1 s mean) [rad/s]",
             title="Paper's best crepitus: stick-slip ripple of the knee")
    left.legend(loc="lower left", fontsize=8)
    ks = np.array(STIFFNESSES)
    right.plot(ks, [rows[k][0] for k in STIFFNESSES], "o-", color="C0",
               label="stick-slip ripple")
    right.plot(ks, [rows[k][1] for k in STIFFNESSES], "^-", color="C2",
               label="tracking deviation")
    right.set(xscale="log", xticks=ks, xticklabels=[f"{k:g}" for k in STIFFNESSES],
              xlabel="hand stiffness [N·m/rad] (damping 0.1 s × stiffness)",
              yscale="log", ylabel="RMS / RMS(φ̇_ref)",
              title="Sensitivity to the hand's impedance")
    right.axvspan(100 * 0.3**2, 300 * 0.4**2, color="C0", alpha=0.12,
                  label="100–300 N/m at 0.3–0.4 m")
    right.axvline(HAND_STIFFNESS, color="C0", ls="--", label="default 12 N·m/rad")
    right.axvline(30.0, color="0.6", ls=":", label="previous 30 N·m/rad")
    twin = right.twinx()
    twin.plot(ks, [rows[k][2] for k in STIFFNESSES], "s--", color="C1")
    twin.set_ylabel("stick phases per second", color="C1")
    twin.set_ylim(0, 40)
    right.minorticks_off()
    right.legend(loc="center right", fontsize=7)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(OUT, dpi=110)
    for k in STIFFNESSES:
        ripple_ratio, deviation, sticks = rows[k]
        print(f"{k:5g} N·m/rad: ripple {ripple_ratio:.4f}, deviation {deviation:.3f}, "
              f"{sticks:.1f} sticks/s")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()

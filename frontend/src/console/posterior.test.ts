import { describe, expect, it } from "vitest";
import { MARGIN } from "./heatmap";
import { estimateLine, historyLines, intervalRows, posteriorPixel } from "./posterior";
import type { Posterior } from "./posterior";

const posterior: Posterior = {
  kind: "threshold",
  parameter: "T_smax",
  unit: "N·m",
  reference: 0.65,
  budget: 40,
  answers: 2,
  question: "Which was stronger?",
  stop_reason: null,
  thresholds: [0.01, 0.1, 1],
  slopes: [1, 4.5, 8],
  posterior: [
    [0.1, 0.1, 0.1],
    [0.1, 0.2, 0.1],
    [0.1, 0.1, 0.1],
  ],
  marginal: [0.3, 0.4, 0.3],
  estimate: { threshold: 0.1, lower: 0.02, upper: 0.5, slope: 4.5 },
  history: [
    { difference: 0.3, comparison_first: true, chosen: "first", correct: true },
    { difference: 0.12, comparison_first: false, chosen: "first", correct: false },
  ],
  trials: [],
};

describe("posteriorPixel", () => {
  it("puts the threshold on a log axis and the slope upwards", () => {
    const [w, h] = [400 + MARGIN.left + MARGIN.right, 200 + MARGIN.top + MARGIN.bottom];
    expect(posteriorPixel(posterior, 0.01, 1, w, h)).toEqual([MARGIN.left, MARGIN.top + 200]);
    expect(posteriorPixel(posterior, 1, 8, w, h)).toEqual([MARGIN.left + 400, MARGIN.top]);
    const [x, y] = posteriorPixel(posterior, 0.1, 4.5, w, h);
    expect(x).toBeCloseTo(MARGIN.left + 200); // 0.1 is halfway between 0.01 and 1 in log
    expect(y).toBeCloseTo(MARGIN.top + 100);
  });

  it("keeps an estimate outside the grid on its edge", () => {
    const [w, h] = [400 + MARGIN.left + MARGIN.right, 200 + MARGIN.top + MARGIN.bottom];
    expect(posteriorPixel(posterior, 5, 0.1, w, h)).toEqual([MARGIN.left + 400, MARGIN.top + 200]);
  });
});

describe("text", () => {
  it("states the estimate with its interval and unit", () => {
    expect(estimateLine(posterior)).toBe(
      "T_smax threshold (Δ above 0.65 N·m) after 2/40 answers: 0.1 N·m [0.02, 0.5], slope 4.5.",
    );
    expect(estimateLine({ ...posterior, stop_reason: "budget reached" })).toMatch(/Stopped: budget reached\.$/);
  });

  it("lists the history with the order and whether the answer named the comparison", () => {
    expect(historyLines(posterior)).toEqual([
      "1. Δ 0.3 N·m, comparison first, answered first ✓",
      "2. Δ 0.12 N·m, comparison second, answered first ✗",
    ]);
  });
});

describe("intervalRows", () => {
  const trial = {
    trial_id: "t1",
    first: { T_k: 0.1, T_smax: 0.72, J: 0.03, k_r: 100 },
    second: { T_k: 0.1, T_smax: 0.65, J: 0.03, k_r: 100 },
    comparison_first: true,
    difference: 0.07,
  };

  it("names each interval's value and role, Δ and what both share", () => {
    expect(intervalRows(trial, "T_smax")).toEqual([
      ["first", "T_smax = 0.72 N·m (comparison)"],
      ["pause", "zero current"],
      ["second", "T_smax = 0.65 N·m (reference)"],
      ["Δ", "0.07 N·m"],
      ["both", "T_k = 0.1 N·m, J = 0.03 kg·m², k_r = 100 N·m/rad"],
    ]);
  });

  it("follows the order: the comparison second", () => {
    const swapped = { ...trial, first: trial.second, second: trial.first, comparison_first: false };
    const rows = intervalRows(swapped, "T_smax");
    expect(rows[0]).toEqual(["first", "T_smax = 0.65 N·m (reference)"]);
    expect(rows[2]).toEqual(["second", "T_smax = 0.72 N·m (comparison)"]);
  });
});

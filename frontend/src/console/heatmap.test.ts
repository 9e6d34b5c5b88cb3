import { describe, expect, it } from "vitest";
import type { AdaptiveInfo, Surface } from "../api";
import { MARGIN, colour, incumbentLine, legend, pixelOf, poolLine, position, range, surfacePath, whoseShown } from "./heatmap";

// A 3 × 2 surface as the API would send it: x linear, y on a log axis.
const surface: Surface = {
  x: "T_smax",
  y: "J",
  x_scale: "linear",
  y_scale: "log",
  x_values: [0.5, 0.75, 1.0],
  y_values: [0.002, 0.04],
  mean: [
    [1.5, 2.0, 2.5],
    [1.2, 1.8, 2.2],
  ],
  sd: [
    [0.3, 0.2, 0.3],
    [0.4, 0.35, 0.5],
  ],
  held: { T_k: 0.1 },
  incumbent: { stimulus: { T_k: 0.1, T_smax: 1.0, J: 0.002 }, mean: 2.5, lower: 2.1, upper: 2.9, probability_best: 0.4 },
  presented: [{ x: 0.5, y: 0.04, rating: 1.2, own: true }],
  answers: 1,
  of: "participant",
  pooled: false,
};

describe("colour", () => {
  it("runs from viridis' dark purple to its yellow and clamps outside [0, 1]", () => {
    expect(colour(0)).toEqual([68, 1, 84]);
    expect(colour(1)).toEqual([253, 231, 37]);
    expect(colour(-3)).toEqual(colour(0));
    expect(colour(7)).toEqual(colour(1));
    expect(colour(Number.NaN)).toEqual(colour(0));
  });
  it("gets brighter along the ramp", () => {
    const luma = (t: number) => colour(t).reduce((a, b) => a + b, 0);
    for (let k = 0; k < 10; k++) expect(luma((k + 1) / 10)).toBeGreaterThan(luma(k / 10));
  });
});

describe("range", () => {
  it("spans the finite values and gives a flat grid a unit range", () => {
    expect(range(surface.mean)).toEqual([1.2, 2.5]);
    expect(range([[2, 2]])).toEqual([2, 3]);
    expect(range([[Number.NaN]])).toEqual([0, 1]);
  });
});

describe("position and pixelOf", () => {
  it("places values linearly, or by their logarithm on a log axis", () => {
    expect(position([0.5, 1.0], 0.75, "linear")).toBeCloseTo(0.5);
    expect(position([0.002, 0.04], Math.sqrt(0.002 * 0.04), "log")).toBeCloseTo(0.5);
    expect(position([0.002, 0.04], 0.021, "linear")).toBeCloseTo(0.5);
  });
  it("puts the first x at the left margin and the first y at the bottom", () => {
    expect(pixelOf(surface, 0.5, 0.002, 400, 300)).toEqual([MARGIN.left, 300 - MARGIN.bottom]);
    expect(pixelOf(surface, 1.0, 0.04, 400, 300)).toEqual([400 - MARGIN.right, MARGIN.top]);
  });
});

describe("legend and incumbent line", () => {
  it("says what the colours span and which parameter is held", () => {
    expect(legend(surface, "mean")).toContain("posterior mean rating 1.2 (dark) to 2.5 (bright)");
    expect(legend(surface, "sd")).toContain("posterior SD 0.2 (dark) to 0.5 (bright)");
    expect(legend(surface, "mean")).toContain("T_k = 0.1 (incumbent)");
  });
  it("gives the incumbent with its interval, or says the map waits for the first answer", () => {
    const info: AdaptiveInfo = {
      kind: "optimize",
      parameters: [],
      fixed: { k_r: 100 },
      budget: 20,
      answers: 0,
      stop_reason: null,
      recommendation: null,
      pooled: false,
      pool: null,
      group_recommendation: null,
    };
    expect(incumbentLine(info)).toContain("after the first answer (0/20)");
    const later = { ...info, answers: 5, recommendation: surface.incumbent };
    expect(incumbentLine(later)).toContain("T_smax 1, J 0.002");
    expect(incumbentLine(later)).toContain("mean 2.50 [2.10, 2.90]");
  });
});

describe("group mode: the participant's or the group's surface", () => {
  const alone: AdaptiveInfo = {
    kind: "optimize",
    parameters: [],
    fixed: { k_r: 100 },
    budget: 20,
    answers: 5,
    stop_reason: null,
    recommendation: surface.incumbent,
    pooled: false,
    pool: null,
    group_recommendation: null,
  };
  const group = { stimulus: { T_k: 0.2, T_smax: 0.8, J: 0.01 }, mean: 2.2, lower: 2.0, upper: 2.4, probability_best: 0.6 };
  const pooled: AdaptiveInfo = { ...alone, pooled: true, pool: { answers: 31, participants: 3, sessions: 4 }, group_recommendation: group };

  it("offers the toggle only for a pooled session, and follows it there", () => {
    expect(whoseShown(alone, "group")).toEqual({ whose: "participant", toggle: false });
    expect(whoseShown(pooled, "group")).toEqual({ whose: "group", toggle: true });
    expect(whoseShown(pooled, "participant")).toEqual({ whose: "participant", toggle: true });
    expect(whoseShown(pooled, "")).toEqual({ whose: "participant", toggle: true });
  });
  it("asks the API for the chosen surface", () => {
    expect(surfacePath("s1", "T_smax", "J", "group")).toBe("/api/sessions/s1/adaptive/surface?x=T_smax&y=J&points=24&of=group");
    expect(surfacePath("s1", "T_k", "J", "participant", 9)).toContain("points=9&of=participant");
  });
  it("gives the group's or this participant's incumbent, with what the pool holds", () => {
    expect(incumbentLine(pooled, "group")).toContain("Group's incumbent after 5/20 answers: T_k 0.2, T_smax 0.8, J 0.01; mean 2.20 [2.00, 2.40]");
    expect(incumbentLine(pooled, "participant")).toContain("This participant's incumbent after 5/20 answers: T_k 0.1, T_smax 1, J 0.002; mean 2.50");
    expect(incumbentLine(pooled, "group")).toContain("the surrogate holds 31 answers from 3 participants (4 sessions)");
    expect(poolLine(alone)).toBe("");
    expect(incumbentLine(alone, "group")).toMatch(/^Incumbent after 5\/20 answers: T_k 0.1/);
  });
  it("says whose surface the legend describes and which dots are this participant's", () => {
    const mine: Surface = { ...surface, pooled: true, presented: [...surface.presented, { x: 1, y: 0.002, rating: 2, own: false }] };
    expect(legend(mine, "mean")).toMatch(/^this participant's surface \(group \+ their offset\): posterior mean/);
    expect(legend({ ...mine, of: "group" }, "sd")).toMatch(/^group surface: posterior SD/);
    expect(legend(mine, "mean")).toContain("● this participant's ratings, ○ others'");
    expect(legend(surface, "mean")).toMatch(/^posterior mean rating/);
  });
});

import { describe, expect, it } from "vitest";
import type { Scale } from "./api";
import { anchorsHighFirst, formatRating, label, middle, newIdempotencyKey, nudge, retryDelayS, snap, ticks } from "./rating";

// Two scales as the API would hand them; the functions know neither.
const fine: Scale = {
  min: 1,
  max: 3,
  step: 0.05,
  decimals: 2,
  anchors: [
    { value: 1, text: "low" },
    { value: 3, text: "high" },
  ],
};
const whole: Scale = {
  min: 0,
  max: 10,
  step: 1,
  decimals: 0,
  anchors: [
    { value: 0, text: "none" },
    { value: 5, text: "some" },
    { value: 10, text: "all" },
  ],
};

describe("snap", () => {
  it("rounds to the grid", () => {
    expect(snap(fine, 2.03)).toBe(2.05);
    expect(snap(fine, 2.02)).toBe(2.0);
    expect(snap(fine, 1.4999999)).toBe(1.5);
    expect(snap(whole, 6.4)).toBe(6);
    expect(snap(whole, 6.6)).toBe(7);
  });
  it("clamps into [min, max]", () => {
    expect(snap(fine, 0.2)).toBe(1.0);
    expect(snap(fine, 7)).toBe(3.0);
    expect(snap(fine, Number.NaN)).toBe(1.0);
    expect(snap(whole, -3)).toBe(0);
    expect(snap(whole, 12)).toBe(10);
  });
});

describe("nudge and middle", () => {
  it("moves one step and stops at the ends", () => {
    expect(nudge(fine, 2.5, 1)).toBe(2.55);
    expect(nudge(fine, 2.5, -1)).toBe(2.45);
    expect(nudge(fine, 3.0, 1)).toBe(3.0);
    expect(nudge(fine, 1.0, -1)).toBe(1.0);
    expect(nudge(whole, 7, 1)).toBe(8);
    expect(nudge(whole, 10, 1)).toBe(10);
  });
  it("starts an untouched scale from the middle", () => {
    expect(nudge(fine, null, 1)).toBe(2.05);
    expect(nudge(fine, null, -1)).toBe(1.95);
    expect(nudge(whole, null, 1)).toBe(6);
    expect(middle(fine)).toBe(2);
    expect(middle(whole)).toBe(5);
  });
});

describe("showing the scale", () => {
  it("formats with the scale's decimals and a question mark until chosen", () => {
    expect(formatRating(fine, null)).toBe("?");
    expect(formatRating(fine, 2.5)).toBe("2.50");
    expect(formatRating(whole, 7)).toBe("7");
  });
  it("labels without trailing zeros", () => {
    expect(label(fine, 1.5)).toBe("1.5");
    expect(label(fine, 0.05)).toBe("0.05");
    expect(label(whole, 10)).toBe("10");
  });
  it("puts ticks on the grid, evenly", () => {
    expect(ticks(fine)).toEqual([1, 1.5, 2, 2.5, 3]);
    expect(ticks(whole)).toEqual([0, 2, 4, 6, 8, 10]);
    expect(ticks({ ...whole, max: 7 })).toEqual([0, 7]);
  });
  it("lists anchors highest first without changing the scale", () => {
    expect(anchorsHighFirst(whole).map((a) => a.text)).toEqual(["all", "some", "none"]);
    expect(whole.anchors[0].text).toBe("none");
  });
});

describe("keys and retries", () => {
  it("makes distinct 32-hex-digit keys", () => {
    const a = newIdempotencyKey();
    expect(a).toMatch(/^[0-9a-f]{32}$/);
    expect(newIdempotencyKey()).not.toBe(a);
  });
  it("backs off and caps the retry delay", () => {
    expect(retryDelayS(0)).toBe(0.5);
    expect(retryDelayS(3)).toBe(4);
    expect(retryDelayS(10)).toBe(5);
  });
});

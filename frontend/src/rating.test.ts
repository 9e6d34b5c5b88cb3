import { describe, expect, it } from "vitest";
import { formatRating, newIdempotencyKey, nudge, retryDelayS, snap } from "./rating";

describe("snap", () => {
  it("rounds to the 0.05 grid", () => {
    expect(snap(2.03)).toBe(2.05);
    expect(snap(2.02)).toBe(2.0);
    expect(snap(1.4999999)).toBe(1.5);
  });
  it("clamps into [1, 3]", () => {
    expect(snap(0.2)).toBe(1.0);
    expect(snap(7)).toBe(3.0);
    expect(snap(Number.NaN)).toBe(1.0);
  });
});

describe("nudge", () => {
  it("moves one fine step and stops at the ends", () => {
    expect(nudge(2.5, 1)).toBe(2.55);
    expect(nudge(2.5, -1)).toBe(2.45);
    expect(nudge(3.0, 1)).toBe(3.0);
    expect(nudge(1.0, -1)).toBe(1.0);
  });
  it("starts an untouched scale from the middle", () => {
    expect(nudge(null, 1)).toBe(2.05);
    expect(nudge(null, -1)).toBe(1.95);
  });
});

describe("formatting and keys", () => {
  it("shows a question mark until a value is chosen", () => {
    expect(formatRating(null)).toBe("?");
    expect(formatRating(2.5)).toBe("2.50");
  });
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

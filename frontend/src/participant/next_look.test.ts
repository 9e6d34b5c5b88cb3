import { describe, expect, it } from "vitest";
import { AFTER_CHANGE_MS, POLL_MS, earlyLookMs } from "./next_look";
import type { TwoIntervalTiming } from "./two_interval";

const timing: TwoIntervalTiming = {
  interval_seconds: 2,
  pause_seconds: 1.5,
  question: "Which was stronger?",
  first_value: 1,
  second_value: 2,
};

describe("earlyLookMs", () => {
  it("asks just after a rating trial ends when that comes before the next poll", () => {
    expect(earlyLookMs("trial", 0.1, null)).toBeCloseTo(100 + AFTER_CHANGE_MS);
    expect(earlyLookMs("trial", 0.01, null)).toBeCloseTo(10 + AFTER_CHANGE_MS);
  });

  it("leaves it to the regular poll when the end is further off", () => {
    expect(earlyLookMs("trial", 10, null)).toBeNull();
    expect(earlyLookMs("trial", (POLL_MS - AFTER_CHANGE_MS) / 1000, null)).toBeNull();
    expect(earlyLookMs("trial", 0.2, null, 200)).toBeNull(); // a slower poll: its own bound
    expect(earlyLookMs("trial", 0.2, null, 400)).toBeCloseTo(200 + AFTER_CHANGE_MS);
  });

  it("asks just after each segment of a two-interval trial ends", () => {
    // 5.5 s long: first until 3.5 s left, the pause until 2 s left, then the second
    expect(earlyLookMs("trial", 3.6, timing)).toBeCloseTo(100 + AFTER_CHANGE_MS); // first ends
    expect(earlyLookMs("trial", 2.15, timing)).toBeCloseTo(150 + AFTER_CHANGE_MS); // pause ends
    expect(earlyLookMs("trial", 0.05, timing)).toBeCloseTo(50 + AFTER_CHANGE_MS); // trial ends
    expect(earlyLookMs("trial", 3.0, timing)).toBeNull(); // mid-pause: 1 s to go
  });

  it("never asks early outside a running trial or once its time has run out", () => {
    for (const phase of ["waiting", "rating", "done"]) expect(earlyLookMs(phase, 0.1, null)).toBeNull();
    expect(earlyLookMs("trial", null, null)).toBeNull();
    expect(earlyLookMs("trial", 0, null)).toBeNull();
    expect(earlyLookMs("trial", -0.2, timing)).toBeNull();
  });
});

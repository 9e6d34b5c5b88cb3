import { describe, expect, it } from "vitest";
import { answerValue, countdown, intervalOf, liveSegment, savedText, segmentTitle, totalSeconds } from "./two_interval";
import type { TwoIntervalTiming } from "./two_interval";

const timing: TwoIntervalTiming = {
  interval_seconds: 20,
  pause_seconds: 1,
  question: "Which was stronger?",
  first_value: 1,
  second_value: 2,
};

describe("liveSegment", () => {
  it("is the first interval from the start until its end", () => {
    expect(totalSeconds(timing)).toBe(41);
    expect(liveSegment(timing, 41)).toEqual({ segment: "first", secondsLeft: 20 });
    expect(liveSegment(timing, 21.5)).toEqual({ segment: "first", secondsLeft: 0.5 });
  });

  it("is the pause between the intervals, then the second interval", () => {
    expect(liveSegment(timing, 21)).toEqual({ segment: "pause", secondsLeft: 1 });
    expect(liveSegment(timing, 20.25)).toEqual({ segment: "pause", secondsLeft: 0.25 });
    expect(liveSegment(timing, 20)).toEqual({ segment: "second", secondsLeft: 20 });
    expect(liveSegment(timing, 3)).toEqual({ segment: "second", secondsLeft: 3 });
  });

  it("clamps a time left outside the trial", () => {
    expect(liveSegment(timing, 50)).toEqual({ segment: "first", secondsLeft: 20 });
    expect(liveSegment(timing, -2)).toEqual({ segment: "second", secondsLeft: 0 });
  });

  it("has no pause segment when the pause is zero", () => {
    const noPause = { ...timing, pause_seconds: 0 };
    expect(liveSegment(noPause, 20)).toEqual({ segment: "second", secondsLeft: 20 });
  });
});

describe("labels and answers", () => {
  it("titles each segment and counts whole seconds up", () => {
    expect([segmentTitle("first"), segmentTitle("pause"), segmentTitle("second")]).toEqual(["First", "Pause", "Second"]);
    expect(countdown(0.2)).toBe("1");
    expect(countdown(3)).toBe("3");
    expect(countdown(-1)).toBe("0");
  });

  it("maps the buttons to the server's values and back", () => {
    expect(answerValue(timing, "first")).toBe(1);
    expect(answerValue(timing, "second")).toBe(2);
    expect(intervalOf(timing, 2)).toBe("second");
    expect(intervalOf(timing, 1.5)).toBeNull();
    expect(savedText(timing, 1)).toBe("Saved ✓ You chose the first.");
  });
});

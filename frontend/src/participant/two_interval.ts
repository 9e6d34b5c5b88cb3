// Two-interval (threshold) trials on the participant screen (issue 14): which interval is live
// ("first", "pause", "second") with its own countdown, from the trial's seconds left and the
// session's timing, and the answer value of each button. Pure functions, no DOM. The screen
// gets only the timing and the question from the server, never the stimuli or which interval
// held the comparison.
import type { components } from "../api-schema";

export type TwoIntervalTiming = components["schemas"]["TwoIntervalOut"];
export type Interval = "first" | "second";
export type Segment = Interval | "pause";

export interface LiveSegment {
  segment: Segment;
  /** Seconds left in this segment (≥ 0). */
  secondsLeft: number;
}

/** The whole trial's length: interval, pause, interval [s]. */
export function totalSeconds(timing: TwoIntervalTiming): number {
  return 2 * timing.interval_seconds + timing.pause_seconds;
}

/** The segment live when the trial has ``secondsLeft`` seconds to run, and its time left. */
export function liveSegment(timing: TwoIntervalTiming, secondsLeft: number): LiveSegment {
  const total = totalSeconds(timing);
  const elapsed = Math.min(total, Math.max(0, total - secondsLeft));
  const firstEnd = timing.interval_seconds;
  const pauseEnd = firstEnd + timing.pause_seconds;
  if (elapsed < firstEnd) return { segment: "first", secondsLeft: firstEnd - elapsed };
  if (elapsed < pauseEnd) return { segment: "pause", secondsLeft: pauseEnd - elapsed };
  return { segment: "second", secondsLeft: Math.max(0, total - elapsed) };
}

/** What the screen says while a segment is live. */
export function segmentTitle(segment: Segment): string {
  if (segment === "first") return "First";
  if (segment === "second") return "Second";
  return "Pause";
}

/** The countdown shown: whole seconds, rounded up (0.2 s left shows 1). */
export function countdown(secondsLeft: number): string {
  return Math.ceil(Math.max(0, secondsLeft)).toString();
}

/** The answer value the server takes for a button. */
export function answerValue(timing: TwoIntervalTiming, interval: Interval): number {
  return interval === "first" ? timing.first_value : timing.second_value;
}

/** The interval an answer value names (null if it names neither). */
export function intervalOf(timing: TwoIntervalTiming, value: number): Interval | null {
  if (value === timing.first_value) return "first";
  if (value === timing.second_value) return "second";
  return null;
}

/** "Saved ✓ You chose the second." for a committed answer. */
export function savedText(timing: TwoIntervalTiming, value: number): string {
  const interval = intervalOf(timing, value);
  return interval === null ? "Saved ✓" : `Saved ✓ You chose the ${interval}.`;
}

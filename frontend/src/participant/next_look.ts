// When the participant screen looks at the server again sooner than its regular poll: a running
// trial's next change (the end of a two-interval trial's segment, or the trial's end, when the
// rating screen comes) is known from the state's seconds left, so the screen asks again just
// after it instead of up to a whole poll later. Pure function, no DOM, no clock.
import { liveSegment } from "./two_interval";
import type { TwoIntervalTiming } from "./two_interval";

/** How often the participant screen polls its state [ms]. */
export const POLL_MS = 300;

/** How long after a change is due the screen asks [ms]: the server's own end of the trial (its
 *  countdown, then storing the trace) comes a little after the time left runs out. */
export const AFTER_CHANGE_MS = 50;

/**
 * Milliseconds from now until the screen should ask for its state again, when that is sooner
 * than the next regular poll (``pollMs`` from now at most); ``null`` when the regular poll comes
 * first, when no trial is running, or when its time left has already run out (then the regular
 * poll takes over, so a server slow to end the trial is not asked more often than usual).
 */
export function earlyLookMs(
  phase: string,
  secondsLeft: number | null,
  timing: TwoIntervalTiming | null,
  pollMs: number = POLL_MS,
): number | null {
  if (phase !== "trial" || secondsLeft === null || secondsLeft <= 0) return null;
  const untilChangeS = timing ? liveSegment(timing, secondsLeft).secondsLeft : secondsLeft;
  const delay = untilChangeS * 1000 + AFTER_CHANGE_MS;
  return delay < pollMs ? delay : null;
}

// The rating scale of the session's experiment file (its [scale] table), as the API hands it:
// min to max in steps of step, shown with `decimals` places, with anchor statements. Nothing here
// knows a particular scale. Pure functions, unit-tested with vitest.
import type { Scale } from "./api";

/** Round to the scale's decimals, so 2.05 stays 2.05 and not 2.0500000001. */
function tidy(scale: Scale, value: number): number {
  return Number(value.toFixed(scale.decimals));
}

/** Snap to the scale's grid and clamp into [min, max]. */
export function snap(scale: Scale, value: number): number {
  if (!Number.isFinite(value)) return scale.min;
  const steps = Math.round((value - scale.min) / scale.step);
  const snapped = scale.min + steps * scale.step;
  return tidy(scale, Math.min(scale.max, Math.max(scale.min, snapped)));
}

/** The grid point nearest the middle: where an untouched slider rests (nothing is chosen). */
export function middle(scale: Scale): number {
  return snap(scale, (scale.min + scale.max) / 2);
}

/** One step up (+1) or down (−1). An untouched scale (null) starts from the middle. */
export function nudge(scale: Scale, current: number | null, direction: 1 | -1): number {
  const base = current ?? (scale.min + scale.max) / 2;
  return snap(scale, base + direction * scale.step);
}

/** A rating as the participant and the experimenter see it: "2.35", "7"; "?" when unset. */
export function formatRating(scale: Scale, value: number | null): string {
  return value === null ? "?" : value.toFixed(scale.decimals);
}

/** A scale value as a short label, without trailing zeros: "1", "1.5", "0.05". */
export function label(scale: Scale, value: number): string {
  return String(tidy(scale, value));
}

/** The anchor statements, highest value first (the order the participant reads them). */
export function anchorsHighFirst(scale: Scale): Scale["anchors"] {
  return [...scale.anchors].sort((a, b) => b.value - a.value);
}

/** Evenly spaced tick values on the grid from min to max: 4 or 5 intervals when the step
 *  count allows, else 2, 3 or 6, else just the two ends. */
export function ticks(scale: Scale): number[] {
  const steps = Math.round((scale.max - scale.min) / scale.step);
  const intervals = [4, 5, 2, 3, 6].find((n) => steps % n === 0 && steps >= n) ?? 1;
  return Array.from({ length: intervals + 1 }, (_, i) => tidy(scale, scale.min + ((i * steps) / intervals) * scale.step));
}

/** A fresh idempotency key for one rating submission (survives retries, not a new choice). */
export function newIdempotencyKey(): string {
  const bytes = new Uint8Array(16);
  crypto.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

/** Seconds to wait before retry number `attempt` (0-based): 0.5, 1, 2, 4, then 5 s. */
export function retryDelayS(attempt: number): number {
  return Math.min(5, 0.5 * 2 ** Math.max(0, attempt));
}

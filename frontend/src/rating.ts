// The continuous rating scale of the paper (1 = not at all similar … 3 = like patients I treated),
// in 0.05 steps. Pure functions, unit-tested with vitest.

export const SCALE_MIN = 1.0;
export const SCALE_MAX = 3.0;
export const SCALE_STEP = 0.05;

export const ANCHORS: ReadonlyArray<{ value: number; text: string }> = [
  { value: 3, text: "I have treated patients with symptoms similar to the simulated resistances." },
  { value: 2, text: "The simulated resistance is partly similar to that of real crepitus." },
  { value: 1, text: "The simulated resistance is not at all similar to that of crepitus." },
];

/** Snap to the 0.05 grid and clamp into [1, 3]; rounding avoids 2.0500000001. */
export function snap(value: number): number {
  if (!Number.isFinite(value)) return SCALE_MIN;
  const steps = Math.round((value - SCALE_MIN) / SCALE_STEP);
  const snapped = SCALE_MIN + steps * SCALE_STEP;
  const clamped = Math.min(SCALE_MAX, Math.max(SCALE_MIN, snapped));
  return Math.round(clamped * 100) / 100;
}

/** One fine step up (+1) or down (−1). An untouched scale (null) starts from the middle. */
export function nudge(current: number | null, direction: 1 | -1): number {
  const base = current ?? (SCALE_MIN + SCALE_MAX) / 2;
  return snap(base + direction * SCALE_STEP);
}

export function formatRating(value: number | null): string {
  return value === null ? "?" : value.toFixed(2);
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

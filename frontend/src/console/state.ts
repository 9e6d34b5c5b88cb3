// The experimenter console's state, and the pure decisions about it: which trial the buttons act
// on, which buttons may be pressed, what the rating box says, what each row of the trials table
// shows. No DOM, no network: unit-tested with vitest (state.test.ts). view.ts draws the results.
import type { DeviceStatus, LinkQuality, Params, Session, TabletPairing, Trial } from "../api";
import { formatRating } from "../rating";

/** Everything the console knows; owned by the wiring (main.ts), passed to these functions. */
export interface ConsoleState {
  session: Session | null;
  device: DeviceStatus | null;
  /** Whether the experimenter chose to see the trial's parameters. */
  revealed: boolean;
  /** A request the experimenter started is in flight (buttons wait for it). */
  busy: boolean;
  /** The session's paired tablets; null until listed. */
  pairings: TabletPairing[] | null;
  /** Why the tablets could not be listed, if they could not. */
  pairingsError: string | null;
}

export function initialState(): ConsoleState {
  return { session: null, device: null, revealed: false, busy: false, pairings: null, pairingsError: null };
}

const words = (status: string): string => status.replaceAll("_", " ");

/** The trial that ended most recently (by its end time), if any. */
export function lastEnded(s: Session): Trial | null {
  let best: Trial | null = null;
  for (const t of s.trials) if (t.ended_at && (!best || (best.ended_at ?? "") < t.ended_at)) best = t;
  return best;
}

/** The trial the buttons act on: the running or unrated one, or else the one that ended last. */
export function targetTrial(s: Session): Trial | null {
  const active = s.phase === "running" || s.phase === "awaiting_rating";
  if (active && s.current_trial) return s.current_trial;
  return lastEnded(s);
}

/** The trial the headline and the parameters describe: the current (or next) one, else the target. */
export function shownTrial(s: Session): Trial | null {
  return s.current_trial ?? targetTrial(s);
}

export interface Headline {
  title: string;
  sub: string;
  progressText: string;
  countdown: string;
  actsOn: string;
}

export function headline(s: Session): Headline {
  const shown = shownTrial(s);
  const target = targetTrial(s);
  const k = shown ? shown.overall_index : Math.min(s.done_trials + 1, s.total_trials);
  const where = shown ? ` · set ${shown.set_index} of ${s.set_count}, #${shown.index_in_set}` : "";
  return {
    title: s.phase === "complete" ? "Session complete" : `Trial ${k} of ${s.total_trials}`,
    sub: `${s.participant} · ${s.experiment}${where} · ${words(s.phase)}`,
    progressText: `${s.done_trials} of ${s.total_trials} done`,
    countdown: s.seconds_left === null ? "–" : `${s.seconds_left.toFixed(1)} s`,
    actsOn: target ? `Trial ${target.overall_index} (${words(target.status)})` : "No trial yet",
  };
}

/** Whether each button may be pressed (`true` = disabled), and why Start is blocked. */
export interface Controls {
  start: { disabled: boolean; title: string };
  end: boolean;
  interrupt: boolean;
  repeat: boolean;
  void: boolean;
  saveNote: boolean;
}

export function controls(s: Session, device: DeviceStatus | null): Controls {
  const target = targetTrial(s);
  const blocked = device !== null && (device.estopped || device.faults.length > 0);
  return {
    start: { disabled: s.phase !== "idle" || blocked, title: blocked ? "Clear the e-stop or the faults first" : "" },
    end: s.phase !== "running",
    interrupt: s.phase !== "running",
    repeat: !target,
    void: !target,
    saveNote: !target,
  };
}

export interface RatingBox {
  text: string;
  kind: "" | "waiting" | "done";
}

/** The rating box: waiting for the tablet, the last rating (on the session's scale), or idle. */
export function ratingBox(s: Session): RatingBox {
  if (s.phase === "awaiting_rating") return { text: "Awaiting rating…", kind: "waiting" };
  const last = lastEnded(s);
  if (s.phase !== "running" && last?.rating != null) {
    const voided = last.status === "voided";
    return {
      text: `Trial ${last.overall_index}: rated ${formatRating(s.scale, last.rating)}${voided ? " (voided)" : ""}`,
      kind: voided ? "" : "done",
    };
  }
  if (s.phase !== "running" && last?.status === "rated") {
    return { text: `Trial ${last.overall_index}: answered`, kind: "done" }; // training: answers
  }
  return { text: s.phase === "running" ? "Trial running" : "–", kind: "" };
}

/** The revealed parameters, with their units. */
export function paramRows(p: Params): [string, string][] {
  return [
    ["T_k", `${p.T_k} N·m`],
    ["T_smax", `${p.T_smax} N·m`],
    ["J", `${p.J} kg·m²`],
    ["k_r", `${p.k_r} N·m/rad`],
  ];
}

/** The rows of a trial's render model when it is not the paper's crepitus alone: the preset's
 * name, then one row per component ("kind name": its parameters, in file order). */
export function modelRows(model: { [key: string]: unknown }): [string, string][] {
  const rows: [string, string][] = [];
  if (typeof model.name === "string") rows.push(["preset", model.name]);
  const components = Array.isArray(model.component) ? model.component : [];
  for (const component of components as { [key: string]: unknown }[]) {
    const { kind, name, ...values } = component;
    const text = Object.entries(values).map(([k, v]) => `${k} = ${String(v)}`).join(", ");
    rows.push([`${String(kind)} ${String(name)}`, text]);
  }
  return rows;
}

export interface QualityCell {
  text: string;
  title: string;
  degraded: boolean;
}

/** A trial's link quality in a few words (issue 9 item 11); null when the trial has none. */
export function qualityCell(q: LinkQuality | null | undefined): QualityCell | null {
  if (!q) return null;
  const problems = [
    q.bad_frames ? `${q.bad_frames} bad frames` : "",
    q.crc_errors ? `${q.crc_errors} CRC errors` : "",
    q.saturated_ticks ? `${q.saturated_ticks} saturated ticks` : "",
  ].filter(Boolean);
  const samples = `${(q.new_sample_fraction * 100).toFixed(0)} % samples, gap ${q.longest_gap_ms.toFixed(0)} ms`;
  return {
    text: (q.degraded ? "degraded: " : "") + samples,
    title: [samples, ...problems].join("; "),
    degraded: q.degraded,
  };
}

/** What the trace column offers: a warning that the trace was lost, a download, or nothing. */
export function traceCell(t: Trial): "missing" | "download" | null {
  if (t.trace_missing === true || t.status === "trace_missing") return "missing";
  return t.started_at && t.ended_at ? "download" : null;
}

export interface TrialRow {
  id: string;
  className: string;
  cells: [string, string, string, string];
  quality: QualityCell | null;
  trace: "missing" | "download" | null;
}

export function trialRows(s: Session): TrialRow[] {
  const current = s.current_trial?.id;
  return s.trials.map((t) => ({
    id: t.id,
    className: t.id === current ? "current" : t.status,
    cells: [String(t.overall_index), String(t.set_index), words(t.status), t.rating === null ? "" : formatRating(s.scale, t.rating)],
    quality: qualityCell(t.quality),
    trace: traceCell(t),
  }));
}

export function tabletsLine(count: number): { text: string; ok: boolean } {
  return { text: count ? `✓ ${count} tablet${count > 1 ? "s" : ""} paired` : "no tablet paired yet", ok: count > 0 };
}

/** A server time as ms since 1970: Unix seconds (a number) or an ISO 8601 string. */
export function toMillis(value: string | number | null | undefined): number | null {
  if (value === null || value === undefined) return null;
  if (typeof value === "number") return Number.isFinite(value) ? value * 1000 : null;
  const ms = Date.parse(value);
  return Number.isNaN(ms) ? null : ms;
}

/** "2 min ago", "12 s ago", "just now". */
export function ago(ms: number, now: number): string {
  const s = Math.max(0, Math.round((now - ms) / 1000));
  if (s < 5) return "just now";
  if (s < 120) return `${s} s ago`;
  return `${Math.round(s / 60)} min ago`;
}

/** One paired tablet as a line of the list: when it paired and when the server last heard it. */
export function pairingLine(p: TabletPairing, now: number, clock: (ms: number) => string): string {
  const paired = toMillis(p.created_at);
  const seen = toMillis(p.last_seen_at);
  const since = paired === null ? "Tablet" : `Tablet paired at ${clock(paired)}`;
  return `${since} · ${seen === null ? "not seen yet" : `last seen ${ago(seen, now)}`}`;
}

export interface LinkChip {
  text: string;
  state: "ok" | "warn";
}

/** The device panel's link chip (issue 9 item 11): refused frames so far, and the last trial's
 * share of ticks with a new sample; "warn" when frames were refused or that trial was degraded. */
export function linkChip(d: DeviceStatus): LinkChip {
  const q = d.last_trial_quality;
  const parts = [d.link_bad_frames ? `${d.link_bad_frames} bad frames` : "link clean"];
  if (q) parts.push(`last trial ${(q.new_sample_fraction * 100).toFixed(0)} % samples`);
  return { text: parts.join(" · "), state: d.link_bad_frames || q?.degraded ? "warn" : "ok" };
}

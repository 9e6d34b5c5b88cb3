import { describe, expect, it } from "vitest";
import type { DeviceStatus, LinkQuality, Session, Trial } from "../api";
import {
  ago,
  controls,
  headline,
  lastEnded,
  pairingLine,
  modelRows,
  paramRows,
  qualityCell,
  linkChip,
  ratingBox,
  tabletsLine,
  targetTrial,
  toMillis,
  traceCell,
  trialRows,
} from "./state";

function trial(n: number, over: Partial<Trial> = {}): Trial {
  return {
    id: `t${n}`,
    overall_index: n,
    set_index: 1,
    index_in_set: n,
    status: "pending",
    rating: null,
    started_at: null,
    ended_at: null,
    reason: null,
    trace_missing: false,
    params: { T_k: 0.1, T_smax: 0.8, J: 0.0025, k_r: 100 },
    notes: [],
    ...over,
  };
}

function session(over: Partial<Session> = {}): Session {
  const trials = over.trials ?? [trial(1), trial(2), trial(3)];
  return {
    id: "s1",
    experiment: "ten",
    experiment_title: "Ten",
    participant: "P01",
    status: "ready",
    phase: "idle",
    total_trials: trials.length,
    done_trials: 0,
    set_count: 1,
    current_trial: trials.find((t) => t.status === "pending") ?? null,
    seconds_left: null,
    trial_seconds: 60,
    tablets_paired: 0,
    scale: { min: 0, max: 10, step: 1, decimals: 0, anchors: [{ value: 0, text: "none" }] },
    trials,
    ...over,
  };
}

const rated = (n: number, rating: number, ended: string, over: Partial<Trial> = {}) =>
  trial(n, { status: "rated", rating, started_at: ended, ended_at: ended, ...over });

const device = (over: Partial<DeviceStatus> = {}): DeviceStatus => ({
  device_kind: "sim",
  connected: true,
  running: true,
  torque_enabled: false,
  estopped: false,
  faults: [],
  loop_rate_hz: 1000,
  lateness_p50_ms: 0.01,
  lateness_p99_ms: 0.1,
  lateness_max_ms: 0.5,
  overruns: 0,
  in_trial: false,
  link_bad_frames: 0,
  link_crc_errors: 0,
  last_trial_quality: null,
  renderer: null,
  render_rate_hz: 0,
  ...over,
});

describe("which trial the buttons act on", () => {
  it("is the running or unrated trial while one is active", () => {
    const running = trial(2, { status: "running", started_at: "2026-12-13T10:00:01.000Z" });
    const s = session({ phase: "running", trials: [rated(1, 4, "2026-12-13T10:00:00.000Z"), running, trial(3)], current_trial: running });
    expect(targetTrial(s)?.id).toBe("t2");
    expect(targetTrial({ ...s, phase: "awaiting_rating" })?.id).toBe("t2");
  });

  it("is the one that ended last when idle, not the next pending one", () => {
    const s = session({
      trials: [rated(1, 3, "2026-12-13T10:00:05.000Z"), rated(2, 7, "2026-12-13T10:00:09.000Z"), trial(3)],
    });
    expect(s.current_trial?.id).toBe("t3");
    expect(targetTrial(s)?.id).toBe("t2");
    expect(lastEnded(s)?.id).toBe("t2");
  });

  it("is none before the first trial", () => {
    expect(targetTrial(session())).toBeNull();
  });
});

describe("what may be pressed", () => {
  it("allows Start only when idle and the device is clear", () => {
    expect(controls(session(), device()).start).toEqual({ disabled: false, title: "" });
    expect(controls(session({ phase: "running" }), device()).start.disabled).toBe(true);
    const latched = controls(session(), device({ estopped: true })).start;
    expect(latched).toEqual({ disabled: true, title: "Clear the e-stop or the faults first" });
    expect(controls(session(), device({ faults: ["stale_samples"] })).start.disabled).toBe(true);
  });

  it("allows End and Interrupt only while running", () => {
    const running = controls(session({ phase: "running" }), device());
    expect([running.end, running.interrupt]).toEqual([false, false]);
    const idle = controls(session(), device());
    expect([idle.end, idle.interrupt]).toEqual([true, true]);
  });

  it("allows Repeat, Void and a note only when there is a trial to act on", () => {
    const none = controls(session(), null);
    expect([none.repeat, none.void, none.saveNote]).toEqual([true, true, true]);
    const after = controls(session({ trials: [rated(1, 5, "2026-12-13T10:00:00.000Z"), trial(2)] }), null);
    expect([after.repeat, after.void, after.saveNote]).toEqual([false, false, false]);
  });
});

describe("the rating box", () => {
  it("waits for the tablet", () => {
    expect(ratingBox(session({ phase: "awaiting_rating" }))).toEqual({ text: "Awaiting rating…", kind: "waiting" });
  });
  it("shows the last rating on the session's scale", () => {
    const s = session({ trials: [rated(1, 7, "2026-12-13T10:00:00.000Z"), trial(2)] });
    expect(ratingBox(s)).toEqual({ text: "Trial 1: rated 7", kind: "done" });
    const fine = { ...s, scale: { ...s.scale, min: 1, max: 3, step: 0.05, decimals: 2 } };
    expect(ratingBox(fine).text).toBe("Trial 1: rated 7.00");
  });
  it("marks a voided rating and says when a trial runs", () => {
    const s = session({ trials: [rated(1, 2, "2026-12-13T10:00:00.000Z", { status: "voided" })] });
    expect(ratingBox(s)).toEqual({ text: "Trial 1: rated 2 (voided)", kind: "" });
    expect(ratingBox({ ...s, phase: "running" })).toEqual({ text: "Trial running", kind: "" });
    expect(ratingBox(session())).toEqual({ text: "–", kind: "" });
  });
});

describe("the headline", () => {
  it("names the trial, the set and the phase", () => {
    const h = headline(session({ done_trials: 1, trials: [rated(1, 1, "2026-12-13T10:00:00.000Z"), trial(2), trial(3)] }));
    expect(h.title).toBe("Trial 2 of 3");
    expect(h.sub).toBe("P01 · ten · set 1 of 1, #2 · idle");
    expect(h.progressText).toBe("1 of 3 done");
    expect(h.actsOn).toBe("Trial 1 (rated)");
    expect(headline(session({ phase: "complete", current_trial: null })).title).toBe("Session complete");
    expect(headline(session({ phase: "running", seconds_left: 12.345 })).countdown).toBe("12.3 s");
  });
});

describe("the trials table", () => {
  const quality = (over: Partial<LinkQuality> = {}): LinkQuality => ({
    ticks: 5000,
    new_sample_fraction: 0.964,
    longest_gap_ms: 3.2,
    bad_frames: 0,
    crc_errors: 0,
    saturated_ticks: 0,
    degraded: false,
    ...over,
  });

  it("renders nothing for a trial without quality", () => {
    expect(qualityCell(undefined)).toBeNull();
    expect(qualityCell(null)).toBeNull();
  });

  it("summarises the link and flags a degraded one", () => {
    expect(qualityCell(quality())).toEqual({ text: "96 % samples, gap 3 ms", title: "96 % samples, gap 3 ms", degraded: false });
    const bad = qualityCell(quality({ new_sample_fraction: 0.68, longest_gap_ms: 21.6, crc_errors: 12, bad_frames: 3, saturated_ticks: 40, degraded: true }));
    expect(bad?.degraded).toBe(true);
    expect(bad?.text).toBe("degraded: 68 % samples, gap 22 ms");
    expect(bad?.title).toBe("68 % samples, gap 22 ms; 3 bad frames; 12 CRC errors; 40 saturated ticks");
  });

  it("warns of a missing trace and offers the others for download", () => {
    const ended = { started_at: "2026-12-13T10:00:00.000Z", ended_at: "2026-12-13T10:01:00.000Z" };
    expect(traceCell(trial(1, { ...ended, status: "rated", trace_missing: true }))).toBe("missing");
    expect(traceCell(trial(1, { ...ended, status: "trace_missing" }))).toBe("missing");
    expect(traceCell(trial(1, { ...ended, status: "rated", trace_missing: false }))).toBe("download");
    expect(traceCell(trial(1, { ...ended, status: "rated" }))).toBe("download");
    expect(traceCell(trial(1))).toBeNull();
  });

  it("formats ratings on the session's scale and marks the current trial", () => {
    const s = session({ trials: [rated(1, 7, "2026-12-13T10:00:00.000Z", { quality: quality() }), trial(2)] });
    const rows = trialRows(s);
    expect(rows.map((r) => r.cells)).toEqual([
      ["1", "1", "rated", "7"],
      ["2", "1", "pending", ""],
    ]);
    expect(rows.map((r) => r.className)).toEqual(["rated", "current"]);
    expect(rows[0].quality?.text).toBe("96 % samples, gap 3 ms");
    expect(rows[1].quality).toBeNull();
  });
});

describe("tablets", () => {
  it("counts paired tablets", () => {
    expect(tabletsLine(0)).toEqual({ text: "no tablet paired yet", ok: false });
    expect(tabletsLine(2)).toEqual({ text: "✓ 2 tablets paired", ok: true });
  });

  it("reads server times given as Unix seconds or ISO strings", () => {
    expect(toMillis(1_700_000_000.5)).toBe(1_700_000_000_500);
    expect(toMillis("2026-12-13T10:00:00.000Z")).toBe(Date.UTC(2026, 11, 13, 10));
    expect(toMillis(null)).toBeNull();
    expect(toMillis("yesterday")).toBeNull();
  });

  it("describes each tablet by when it paired and was last heard", () => {
    const now = Date.UTC(2026, 11, 13, 10, 5);
    const clock = (ms: number) => new Date(ms).toISOString().slice(11, 16);
    const line = pairingLine(
      { id: "p1", created_at: "2026-12-13T10:00:00Z", expires_at: null, last_seen_at: new Date(now - 30_000).toISOString() },
      now,
      clock,
    );
    expect(line).toBe("Tablet paired at 10:00 · last seen 30 s ago");
    expect(pairingLine({ id: "p2", created_at: new Date(now).toISOString(), expires_at: null, last_seen_at: null }, now, clock)).toBe(
      "Tablet paired at 10:05 · not seen yet",
    );
    expect(ago(now - 1000, now)).toBe("just now");
    expect(ago(now - 600_000, now)).toBe("10 min ago");
  });

  it("lists the parameters with their units", () => {
    expect(paramRows({ T_k: 0.1, T_smax: 0.8, J: 0.0025, k_r: 100 })).toEqual([
      ["T_k", "0.1 N·m"],
      ["T_smax", "0.8 N·m"],
      ["J", "0.0025 kg·m²"],
      ["k_r", "100 N·m/rad"],
    ]);
  });

  it("lists a preset's components with their parameters", () => {
    const model = {
      name: "spasticity-mas-2",
      component: [
        { kind: "spasticity", name: "catch", gain: 1.2, threshold: 0.4 },
        { kind: "rigidity", name: "tone", torque: 0.3 },
      ],
    };
    expect(modelRows(model)).toEqual([
      ["preset", "spasticity-mas-2"],
      ["spasticity catch", "gain = 1.2, threshold = 0.4"],
      ["rigidity tone", "torque = 0.3"],
    ]);
    expect(modelRows({ component: [] })).toEqual([]);
  });
});

describe("the device panel's link chip", () => {
  it("is clean before any trial and says how the last trial's samples arrived", () => {
    expect(linkChip(device())).toEqual({ text: "link clean", state: "ok" });
    const q = { ticks: 5000, new_sample_fraction: 0.684, longest_gap_ms: 21.6, bad_frames: 40, crc_errors: 12, saturated_ticks: 0, degraded: true };
    expect(linkChip(device({ link_bad_frames: 40, link_crc_errors: 12, last_trial_quality: q }))).toEqual({
      text: "40 bad frames · last trial 68 % samples",
      state: "warn",
    });
    expect(linkChip(device({ last_trial_quality: { ...q, bad_frames: 0, degraded: false, new_sample_fraction: 1 } }))).toEqual({
      text: "link clean · last trial 100 % samples",
      state: "ok",
    });
  });
});

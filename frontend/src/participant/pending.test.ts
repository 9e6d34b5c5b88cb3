import { describe, expect, it } from "vitest";
import { ApiError } from "../api";
import {
  LEGACY_KEY,
  adoptLegacy,
  afterFailure,
  forget,
  keep,
  pendingFor,
  pendingOfSession,
  resendOnceReachable,
  type KeyStore,
  type PendingRating,
} from "./pending";

/** An in-memory Storage with the same key/length semantics as localStorage. */
function memoryStore(): KeyStore & { size(): number } {
  const map = new Map<string, string>();
  return {
    getItem: (k) => map.get(k) ?? null,
    setItem: (k, v) => void map.set(k, String(v)),
    removeItem: (k) => void map.delete(k),
    key: (i) => [...map.keys()][i] ?? null,
    get length() {
      return map.size;
    },
    size: () => map.size,
  };
}

const item = (trial: string, value: number, at: number, session = "S1"): PendingRating => ({
  session_id: session,
  trial_id: trial,
  value,
  idempotency_key: `key-${session}-${trial}-${value}`,
  confirmed_at: at,
});

const apiError = (status: number) => new ApiError(status, { error: "e", detail: "d", accepted: null });

describe("keeping pending ratings", () => {
  it("keeps one per session and trial, with its idempotency key", () => {
    const store = memoryStore();
    keep(store, item("T1", 2.35, 10));
    keep(store, item("T1", 2.5, 20)); // confirmed again: replaces
    keep(store, item("T2", 1.0, 30));
    expect(pendingFor(store, "S1", "T1")).toEqual(item("T1", 2.5, 20));
    expect(pendingOfSession(store, "S1").map((p) => p.trial_id)).toEqual(["T1", "T2"]);
  });

  it("lists a session's ratings oldest first and leaves other sessions' alone", () => {
    const store = memoryStore();
    keep(store, item("T9", 3, 50));
    keep(store, item("T3", 2, 5));
    keep(store, item("T1", 1, 1, "S2"));
    expect(pendingOfSession(store, "S1").map((p) => p.trial_id)).toEqual(["T3", "T9"]);
    expect(pendingOfSession(store, "S2")).toEqual([item("T1", 1, 1, "S2")]);
    expect(pendingOfSession(store, "S")).toEqual([]); // no prefix matches across sessions
  });

  it("forgets only the acknowledged one", () => {
    const store = memoryStore();
    keep(store, item("T1", 2, 1));
    keep(store, item("T2", 2, 2));
    forget(store, { session_id: "S1", trial_id: "T1" });
    expect(pendingFor(store, "S1", "T1")).toBeNull();
    expect(pendingFor(store, "S1", "T2")).not.toBeNull();
  });

  it("ignores unreadable entries instead of throwing", () => {
    const store = memoryStore();
    store.setItem("crepitus.pending_rating.S1.T1", "{not json");
    store.setItem("crepitus.pending_rating.S1.T2", JSON.stringify({ trial_id: "T2" }));
    expect(pendingOfSession(store, "S1")).toEqual([]);
  });

  it("adopts a rating kept under the old single key into the paired session", () => {
    const store = memoryStore();
    store.setItem(LEGACY_KEY, JSON.stringify({ trial_id: "T4", value: 1.75, idempotency_key: "abcdefgh" }));
    adoptLegacy(store, "S7");
    expect(store.getItem(LEGACY_KEY)).toBeNull();
    expect(pendingFor(store, "S7", "T4")).toEqual({
      session_id: "S7",
      trial_id: "T4",
      value: 1.75,
      idempotency_key: "abcdefgh",
      confirmed_at: 0,
    });
  });
});

describe("after a failed send", () => {
  it("keeps the rating across a 401 so it is re-sent after pairing", () => {
    expect(afterFailure(apiError(401))).toBe("pair");
  });
  it("retries when there was no answer, a server error or a rate limit", () => {
    expect(afterFailure(new TypeError("Failed to fetch"))).toBe("retry");
    expect(afterFailure(new DOMException("aborted", "AbortError"))).toBe("retry");
    expect(afterFailure(apiError(500))).toBe("retry");
    expect(afterFailure(apiError(503))).toBe("retry");
    expect(afterFailure(apiError(429))).toBe("retry");
  });
  it("gives up on a definite refusal", () => {
    for (const status of [400, 403, 404, 409, 422]) expect(afterFailure(apiError(status))).toBe("refused");
  });
});

describe("resendOnceReachable", () => {
  it("sends at once when the server answers again after a send got no answer", () => {
    expect(resendOnceReachable(new TypeError("Failed to fetch"))).toBe(true);
    expect(resendOnceReachable(new DOMException("aborted", "AbortError"))).toBe(true);
  });
  it("keeps the back-off when the server answered the send", () => {
    for (const status of [429, 500, 503]) expect(resendOnceReachable(apiError(status))).toBe(false);
  });
  it("never for a send that did not fail, was refused or needs pairing", () => {
    expect(resendOnceReachable(null)).toBe(false);
    for (const status of [401, 409, 422]) expect(resendOnceReachable(apiError(status))).toBe(false);
  });
});

// Ratings the participant submitted that the server has not acknowledged yet. Each is kept in
// localStorage under its session and trial, with its idempotency key, until the server commits
// it (or refuses it for good). A 401 does not drop it: the tablet pairs again (or, with the
// server's persisted tokens, simply keeps its token) and re-sends it with the same key, so the
// server stores it once. Pure logic over a Storage, unit-tested with vitest.
import { ApiError } from "../api";

/** The subset of the Web Storage API used here (localStorage in the page). */
export type KeyStore = Pick<Storage, "getItem" | "setItem" | "removeItem" | "key" | "length">;

export interface PendingRating {
  session_id: string;
  trial_id: string;
  value: number;
  idempotency_key: string;
  /** When the participant confirmed it (ms since 1970), to re-send in order. */
  confirmed_at: number;
}

export const PENDING_PREFIX = "crepitus.pending_rating.";
/** Where the screen kept its one pending rating before ratings were keyed by session. */
export const LEGACY_KEY = "crepitus.pending_rating";

export function pendingKey(sessionId: string, trialId: string): string {
  return `${PENDING_PREFIX}${sessionId}.${trialId}`;
}

function parse(text: string | null): PendingRating | null {
  if (!text) return null;
  try {
    const item = JSON.parse(text) as Partial<PendingRating>;
    const ok =
      typeof item.session_id === "string" &&
      typeof item.trial_id === "string" &&
      typeof item.value === "number" &&
      typeof item.idempotency_key === "string";
    return ok ? ({ confirmed_at: 0, ...item } as PendingRating) : null;
  } catch {
    return null;
  }
}

/** Keep `item` until acknowledged; a second confirmation of the same trial replaces the first. */
export function keep(store: KeyStore, item: PendingRating): void {
  store.setItem(pendingKey(item.session_id, item.trial_id), JSON.stringify(item));
}

/** Forget `item` once the server committed or refused it for good. */
export function forget(store: KeyStore, item: Pick<PendingRating, "session_id" | "trial_id">): void {
  store.removeItem(pendingKey(item.session_id, item.trial_id));
}

/** The pending rating of one trial, if any. */
export function pendingFor(store: KeyStore, sessionId: string, trialId: string): PendingRating | null {
  return parse(store.getItem(pendingKey(sessionId, trialId)));
}

/** Every pending rating of `sessionId`, oldest first. Other sessions' stay kept, unsent: only
 *  a token of their own session may send them. */
export function pendingOfSession(store: KeyStore, sessionId: string): PendingRating[] {
  const found: PendingRating[] = [];
  for (let i = 0; i < store.length; i++) {
    const key = store.key(i);
    if (!key?.startsWith(`${PENDING_PREFIX}${sessionId}.`)) continue;
    const item = parse(store.getItem(key));
    if (item && item.session_id === sessionId) found.push(item);
  }
  return found.sort((a, b) => a.confirmed_at - b.confirmed_at);
}

/** Move a rating kept under the old single key (no session) to the session the tablet is
 *  paired with, so an upgrade loses nothing. */
export function adoptLegacy(store: KeyStore, sessionId: string): void {
  const text = store.getItem(LEGACY_KEY);
  if (text === null) return;
  try {
    const old = JSON.parse(text) as Partial<PendingRating>;
    if (typeof old.trial_id === "string" && typeof old.value === "number" && typeof old.idempotency_key === "string") {
      keep(store, {
        session_id: sessionId,
        trial_id: old.trial_id,
        value: old.value,
        idempotency_key: old.idempotency_key,
        confirmed_at: 0,
      });
    }
  } catch {
    // unreadable: nothing to adopt
  }
  store.removeItem(LEGACY_KEY);
}

/** What to do after a send failed:
 *  - "retry": no answer, a 5xx or a 429; keep it and try again after a pause;
 *  - "pair": 401, the tablet's token is unknown or expired; keep it, pair again, then re-send;
 *  - "refused": any other 4xx (e.g. the trial was voided); drop it and say why. */
export function afterFailure(error: unknown): "retry" | "pair" | "refused" {
  if (!(error instanceof ApiError)) return "retry";
  if (error.status === 401) return "pair";
  if (error.status === 429 || error.status >= 500) return "retry";
  return "refused";
}

/** Whether a send waiting out its retry pause after `error` should go now, because another
 *  request (the state poll) just got an answer: only when the send got no answer at all (the
 *  network was down, the server was restarting), so the server is back. A 5xx or a 429 keeps
 *  its back-off: the server answered and asked for patience. */
export function resendOnceReachable(error: unknown): boolean {
  return error != null && afterFailure(error) === "retry" && !(error instanceof ApiError);
}

// Participant screen: pairing, "Examine the knee" with the time left, then the rating scale of
// the session's experiment (from the server's state, never built in). All state comes from the
// server (GET /api/participant/state, polled every 0.3 s and once more just after a running
// trial's next change, participant/next_look.ts), so a reload resumes where it was. A confirmed
// rating is kept in localStorage (participant/pending.ts) and re-sent until the server
// acknowledges it, across reloads, lost networks and a lost pairing; only then does the screen
// say "saved". Never sees trial parameters.
import "../style.css";
import { Api, describeError } from "../api";
import type { ParticipantState, RatingAck, Scale } from "../api";
import { byId, el, fragmentParam } from "../dom";
import { anchorsHighFirst, formatRating, label, middle, newIdempotencyKey, nudge, retryDelayS, snap, ticks } from "../rating";
import { adoptLegacy, afterFailure, forget, keep, pendingFor, pendingOfSession, resendOnceReachable } from "./pending";
import type { PendingRating } from "./pending";
import { earlyLookMs, POLL_MS } from "./next_look";
import { initTraining } from "./training";
import { answerValue, countdown, liveSegment, savedText, segmentTitle } from "./two_interval";
import type { Interval, TwoIntervalTiming } from "./two_interval";

const TOKEN_STORE = "crepitus.participant_token";
const SESSION_STORE = "crepitus.participant_session";
const SCREENS = ["pair", "waiting", "trial", "rating", "choice", "questions", "done"] as const;
type ScreenId = (typeof SCREENS)[number];

/** Wires the participant page; call once from participant.html. */
export function initParticipant(store: Storage = localStorage): void {
  const api = new Api(store.getItem(TOKEN_STORE));
  let sessionId = store.getItem(SESSION_STORE);
  let state: ParticipantState | null = null;
  let lastScale: Scale | null = null; // kept past a lost pairing, to show a kept rating
  let lastTiming: TwoIntervalTiming | null = null; // a threshold session's timing, likewise
  let shownScale = "";
  let chosen: number | null = null;
  let choiceTrial: string | null = null;
  let sending = false;
  let wake: (() => void) | null = null; // ends the retry pause early (paired again, back online)
  let sendError: unknown = null; // why the send now pausing failed
  let savedUntil = 0;
  let earlyLook: number | null = null; // a one-off poll just after a running trial's next change
  const slider = byId<HTMLInputElement>("scale");

  const show = (id: ScreenId): void => {
    for (const screen of SCREENS) byId(screen).hidden = screen !== id;
  };
  const setNet = (ok: boolean): void => void (byId("net").hidden = ok);
  const fmt = (value: number): string =>
    lastTiming ? (value === lastTiming.first_value ? "first" : "second") : lastScale ? formatRating(lastScale, value) : String(value);
  /** Where the send's progress shows: the two-interval answer's line, or the rating's. */
  const saveState = (): HTMLElement => byId(lastTiming ? "choice-state" : "save-state");
  const kept = (): PendingRating[] => (sessionId ? pendingOfSession(store, sessionId) : []);

  // Training mode's questions, feedback and score (issue 13): rendered when the state has them.
  const training = initTraining(api, store, { show, setNet, unpaired: () => unpaired(), poll: () => poll() });

  // ---- pairing ------------------------------------------------------------------------------

  function unpaired(): void {
    store.removeItem(TOKEN_STORE);
    api.token = null;
    state = null;
    setNet(true); // the server answered: the link is fine, the pairing is not
    byId<HTMLInputElement>("code").value = "";
    show("pair");
    const waiting = kept();
    byId("pair-error").textContent =
      "This tablet's pairing ended. Enter a new code." +
      (waiting.length ? ` Your rating ${waiting.map((p) => fmt(p.value)).join(", ")} is kept and is sent once paired.` : "");
  }

  async function pair(code: string): Promise<void> {
    byId("pair-error").textContent = "";
    try {
      const result = await new Api(null).post<{ token: string; session_id: string }>("/api/pair", { code });
      store.setItem(TOKEN_STORE, result.token);
      store.setItem(SESSION_STORE, result.session_id);
      api.token = result.token;
      sessionId = result.session_id;
      adoptLegacy(store, sessionId); // pairing again never drops a pending rating
      await poll();
      wake?.();
      void sendPending();
      training.resend(sessionId);
    } catch (error) {
      byId("pair-error").textContent = describeError(error);
    }
  }

  byId("pair-button").addEventListener("click", () => void pair(byId<HTMLInputElement>("code").value));
  byId("code").addEventListener("keydown", (event) => {
    if ((event as KeyboardEvent).key === "Enter") void pair(byId<HTMLInputElement>("code").value);
  });

  // ---- the rating scale ---------------------------------------------------------------------

  /** Lays the experiment's scale out (range, step, anchors, ticks) when it is new to the page. */
  function applyScale(scale: Scale): void {
    const key = JSON.stringify(scale);
    if (key === shownScale) return;
    shownScale = key;
    slider.min = String(scale.min);
    slider.max = String(scale.max);
    slider.step = String(scale.step);
    slider.setAttribute("aria-label", `rating from ${label(scale, scale.min)} to ${label(scale, scale.max)}`);
    byId("minus").setAttribute("aria-label", `lower by ${label(scale, scale.step)}`);
    byId("plus").setAttribute("aria-label", `higher by ${label(scale, scale.step)}`);
    byId("anchors").replaceChildren(
      ...anchorsHighFirst(scale).map((a) => el("li", {}, el("strong", {}, label(scale, a.value)), el("span", {}, a.text))),
    );
    byId("scale-ticks").replaceChildren(...ticks(scale).map((t) => el("span", {}, label(scale, t))));
  }

  function choose(value: number): void {
    if (!state) return;
    chosen = snap(state.scale, value);
    choiceTrial = state.trial_id;
    slider.value = String(chosen);
    slider.classList.remove("untouched");
    renderRating();
  }

  slider.addEventListener("input", () => choose(Number(slider.value)));
  byId("minus").addEventListener("click", () => state && choose(nudge(state.scale, chosen, -1)));
  byId("plus").addEventListener("click", () => state && choose(nudge(state.scale, chosen, 1)));

  function renderRating(): void {
    if (!state) return;
    const p = state.trial_id ? pendingFor(store, state.session_id, state.trial_id) : null;
    const saving = p !== null;
    byId("value").textContent = formatRating(state.scale, saving ? p.value : chosen);
    byId("value").classList.toggle("unset", chosen === null && !saving);
    byId("value-hint").hidden = chosen !== null || saving;
    byId<HTMLButtonElement>("submit").disabled = chosen === null || saving;
    for (const id of ["minus", "plus"]) byId<HTMLButtonElement>(id).disabled = saving;
    slider.disabled = saving;
    if (saving && !sending) byId("save-state").textContent = "Saving…";
    if (!saving && byId("save-state").className !== "save-state error") byId("save-state").textContent = "";
  }

  byId("submit").addEventListener("click", () => {
    if (chosen === null || !state?.trial_id) return;
    byId("confirm-value").textContent = fmt(chosen);
    const dialog = byId<HTMLDialogElement>("confirm-rating");
    dialog.returnValue = "";
    dialog.showModal();
    dialog.addEventListener(
      "close",
      () => {
        if (dialog.returnValue !== "ok" || chosen === null || !state?.trial_id) return;
        keep(store, {
          session_id: state.session_id,
          trial_id: state.trial_id,
          value: chosen,
          idempotency_key: newIdempotencyKey(),
          confirmed_at: Date.now(),
        });
        byId("save-state").className = "save-state";
        renderRating();
        void sendPending();
      },
      { once: true },
    );
  });

  /** Sends the kept ratings of this tablet's session, oldest first, until each is acknowledged
   *  or refused for good. A 401 stops here and keeps them for after pairing. */
  async function sendPending(): Promise<void> {
    if (sending) return;
    sending = true;
    try {
      for (let attempt = 0; api.token; ) {
        const item = kept()[0];
        if (!item) return;
        try {
          const ack = await api.post<RatingAck>("/api/participant/ratings", {
            trial_id: item.trial_id,
            value: item.value,
            idempotency_key: item.idempotency_key,
          });
          forget(store, item);
          attempt = 0;
          setNet(true);
          showSaved(ack.value);
          await poll();
          continue;
        } catch (error) {
          const next = afterFailure(error);
          if (next === "pair") return unpaired();
          if (next === "refused") {
            forget(store, item);
            saveState().textContent = `Not saved: ${describeError(error)}`;
            saveState().className = "save-state error";
            await poll();
            continue;
          }
          setNet(false);
          sendError = error;
          saveState().textContent = "Saving… (retrying)";
          await new Promise<void>((resolve) => {
            wake = resolve;
            setTimeout(resolve, retryDelayS(attempt++) * 1000);
          });
          wake = null;
        }
      }
    } finally {
      sending = false;
    }
  }

  // ---- a two-interval (threshold) trial's answer: first or second --------------------------

  function renderChoice(s: ParticipantState, timing: TwoIntervalTiming): void {
    const p = s.trial_id ? pendingFor(store, s.session_id, s.trial_id) : null;
    byId("choice-title").textContent = timing.question;
    byId("choice-progress").textContent = `Trial ${s.trial_number ?? ""} of ${s.total_trials}`;
    for (const id of ["choice-first", "choice-second"]) byId<HTMLButtonElement>(id).disabled = p !== null;
    if (p !== null && !sending) byId("choice-state").textContent = "Saving…";
    if (p === null && byId("choice-state").className !== "save-state error") byId("choice-state").textContent = "";
    show("choice");
  }

  function answer(interval: Interval): void {
    const timing = state?.two_interval;
    if (!state?.trial_id || !timing || pendingFor(store, state.session_id, state.trial_id)) return;
    keep(store, {
      session_id: state.session_id,
      trial_id: state.trial_id,
      value: answerValue(timing, interval),
      idempotency_key: newIdempotencyKey(),
      confirmed_at: Date.now(),
    });
    byId("choice-state").className = "save-state";
    renderChoice(state, timing);
    void sendPending();
  }

  byId("choice-first").addEventListener("click", () => answer("first"));
  byId("choice-second").addEventListener("click", () => answer("second"));

  function showSaved(value: number): void {
    savedUntil = Date.now() + 1500;
    show("waiting");
    byId("waiting-text").textContent = lastTiming ? savedText(lastTiming, value) : `Saved ✓ Your rating ${fmt(value)} is recorded.`;
    byId("waiting-text").className = "saved";
  }

  // ---- state from the server ----------------------------------------------------------------

  function render(s: ParticipantState): void {
    byId("waiting-progress").textContent = s.trial_number ? `Trial ${s.trial_number} of ${s.total_trials}` : `${s.total_trials} trials`;
    if (training.render(s)) return;
    if (s.phase === "done") return show("done");
    if (s.phase === "trial") {
      show("trial");
      const timing = s.two_interval;
      const live = timing && s.seconds_left !== null ? liveSegment(timing, s.seconds_left) : null;
      byId("interval-name").hidden = live === null;
      byId("interval-name").textContent = live ? segmentTitle(live.segment) : "";
      byId("interval-name").dataset.segment = live ? live.segment : "";
      const left = live ? live.secondsLeft : s.seconds_left;
      byId("time-left").textContent = left === null ? "–" : countdown(left);
      byId("trial-progress").textContent = `Trial ${s.trial_number ?? ""} of ${s.total_trials}`;
      return;
    }
    if (s.phase === "rating" && s.two_interval) return renderChoice(s, s.two_interval);
    if (s.phase === "rating") {
      applyScale(s.scale);
      if (choiceTrial !== s.trial_id) {
        chosen = null;
        choiceTrial = s.trial_id;
        slider.classList.add("untouched");
        slider.value = String(middle(s.scale));
        byId("save-state").className = "save-state";
      }
      byId("rating-title").textContent = `Trial ${s.trial_number ?? ""}: how similar was it to crepitus?`;
      show("rating");
      renderRating();
      return;
    }
    if (Date.now() < savedUntil) return;
    const saved = s.saved_rating;
    byId("waiting-text").className = saved !== null ? "saved" : "";
    byId("waiting-text").textContent =
      saved === null
        ? "The next trial starts soon."
        : s.two_interval
          ? `${savedText(s.two_interval, saved)} The next trial starts soon.`
          : `Saved ✓ Your rating ${formatRating(s.scale, saved)} is recorded. The next trial starts soon.`;
    show("waiting");
  }

  async function poll(): Promise<void> {
    if (!api.token) {
      if (byId("pair").hidden) show("pair");
      return;
    }
    try {
      state = await api.get<ParticipantState>("/api/participant/state");
      lastScale = state.scale;
      lastTiming = state.two_interval ?? null;
      if (sessionId !== state.session_id) {
        sessionId = state.session_id;
        store.setItem(SESSION_STORE, sessionId);
        adoptLegacy(store, sessionId);
      }
      setNet(true);
      render(state);
      lookEarly(state);
      training.resend(sessionId);
      if (kept().length && !sending) void sendPending();
      else if (resendOnceReachable(sendError)) wake?.(); // e.g. the server restarted: send now
    } catch (error) {
      if (afterFailure(error) === "pair") unpaired();
      else setNet(false);
    }
  }

  /** Asks again just after the running trial's next change (a segment's or the trial's end)
   *  when that comes before the next regular poll: the screen then changes on time. */
  function lookEarly(s: ParticipantState): void {
    const delay = earlyLookMs(s.phase, s.seconds_left, s.two_interval ?? null);
    if (delay === null || earlyLook !== null) return;
    earlyLook = window.setTimeout(() => {
      earlyLook = null;
      void poll();
    }, delay);
  }

  async function boot(): Promise<void> {
    const code = fragmentParam("code");
    if (code) {
      history.replaceState(null, "", location.pathname);
      await pair(code);
    } else if (!api.token && kept().length) {
      unpaired(); // reloaded while unpaired: say that the rating is still kept
    } else {
      await poll();
    }
    window.addEventListener("online", () => wake?.());
    window.setInterval(() => void poll(), POLL_MS);
  }
  void boot();
}

// Participant screen: pairing, "Examine the knee" with the time left, then the rating scale.
// All state comes from the server (GET /api/participant/state), so a reload resumes where it
// was. A rating is kept in localStorage with its idempotency key and re-sent until the server
// acknowledges it; only then does the screen say "saved". Never sees trial parameters.
import "./style.css";
import { Api, ApiError, byId, describeError, el, fragmentParam } from "./api";
import type { ParticipantState, RatingAck } from "./api";
import { ANCHORS, formatRating, newIdempotencyKey, nudge, retryDelayS, snap } from "./rating";

const TOKEN_STORE = "crepitus.participant_token";
const PENDING_STORE = "crepitus.pending_rating";

interface PendingRating {
  trial_id: string;
  value: number;
  idempotency_key: string;
}

const api = new Api(localStorage.getItem(TOKEN_STORE));
let state: ParticipantState | null = null;
let chosen: number | null = null;
let choiceTrial: string | null = null;
let sending = false;

function show(id: "pair" | "waiting" | "trial" | "rating" | "done"): void {
  for (const screen of ["pair", "waiting", "trial", "rating", "done"]) byId(screen).hidden = screen !== id;
}

function setNet(ok: boolean): void {
  byId("net").hidden = ok;
}

// ---- pairing --------------------------------------------------------------------------------

async function pair(code: string): Promise<void> {
  byId("pair-error").textContent = "";
  try {
    const result = await new Api(null).post<{ token: string }>("/api/pair", { code });
    localStorage.setItem(TOKEN_STORE, result.token);
    localStorage.removeItem(PENDING_STORE);
    api.token = result.token;
    await poll();
  } catch (error) {
    byId("pair-error").textContent = describeError(error);
  }
}

byId("pair-button").addEventListener("click", () => void pair(byId<HTMLInputElement>("code").value));
byId("code").addEventListener("keydown", (event) => {
  if ((event as KeyboardEvent).key === "Enter") void pair(byId<HTMLInputElement>("code").value);
});

// ---- rating scale ---------------------------------------------------------------------------

byId("anchors").replaceChildren(
  ...ANCHORS.map((a) => el("li", {}, el("strong", {}, String(a.value)), el("span", {}, a.text))),
);

const scale = byId<HTMLInputElement>("scale");

function choose(value: number): void {
  chosen = snap(value);
  choiceTrial = state?.trial_id ?? null;
  scale.value = String(chosen);
  scale.classList.remove("untouched");
  renderRating();
}

scale.addEventListener("input", () => choose(Number(scale.value)));
byId("minus").addEventListener("click", () => choose(nudge(chosen, -1)));
byId("plus").addEventListener("click", () => choose(nudge(chosen, 1)));

function pending(): PendingRating | null {
  const text = localStorage.getItem(PENDING_STORE);
  return text ? (JSON.parse(text) as PendingRating) : null;
}

function renderRating(): void {
  const p = pending();
  const saving = p !== null && p.trial_id === state?.trial_id;
  byId("value").textContent = formatRating(saving ? p.value : chosen);
  byId("value").classList.toggle("unset", chosen === null && !saving);
  byId("value-hint").hidden = chosen !== null || saving;
  byId<HTMLButtonElement>("submit").disabled = chosen === null || saving;
  for (const id of ["minus", "plus"]) byId<HTMLButtonElement>(id).disabled = saving;
  scale.disabled = saving;
  byId("save-state").textContent = saving ? "Saving…" : "";
  byId("save-state").className = "save-state";
}

byId("submit").addEventListener("click", () => {
  if (chosen === null || !state?.trial_id) return;
  byId("confirm-value").textContent = formatRating(chosen);
  const dialog = byId<HTMLDialogElement>("confirm-rating");
  dialog.returnValue = "";
  dialog.showModal();
  dialog.addEventListener(
    "close",
    () => {
      if (dialog.returnValue !== "ok" || chosen === null || !state?.trial_id) return;
      const item: PendingRating = { trial_id: state.trial_id, value: chosen, idempotency_key: newIdempotencyKey() };
      localStorage.setItem(PENDING_STORE, JSON.stringify(item));
      renderRating();
      void sendPending();
    },
    { once: true },
  );
});

/** Sends the stored rating until the server acknowledges or refuses it for good. */
async function sendPending(): Promise<void> {
  if (sending) return;
  sending = true;
  try {
    for (let attempt = 0; ; attempt++) {
      const item = pending();
      if (!item) return;
      try {
        const ack = await api.post<RatingAck>("/api/participant/ratings", item);
        localStorage.removeItem(PENDING_STORE);
        setNet(true);
        showSaved(ack.value);
        await poll();
        return;
      } catch (error) {
        if (error instanceof ApiError && error.status !== 429 && error.status < 500) {
          // Refused for good (e.g. the trial was voided): drop it and say why.
          localStorage.removeItem(PENDING_STORE);
          byId("save-state").textContent = `Not saved: ${describeError(error)}`;
          byId("save-state").className = "save-state error";
          await poll();
          return;
        }
        setNet(false);
        byId("save-state").textContent = "Saving… (retrying)";
        await new Promise((resolve) => setTimeout(resolve, retryDelayS(attempt) * 1000));
      }
    }
  } finally {
    sending = false;
  }
}

let savedUntil = 0;
function showSaved(value: number): void {
  savedUntil = Date.now() + 1500;
  show("waiting");
  byId("waiting-text").textContent = `Saved ✓ Your rating ${formatRating(value)} is recorded.`;
  byId("waiting-text").className = "saved";
}

// ---- state from the server ------------------------------------------------------------------

function render(): void {
  if (!state) return;
  const s = state;
  byId("waiting-progress").textContent = s.trial_number
    ? `Trial ${s.trial_number} of ${s.total_trials}`
    : `${s.total_trials} trials`;
  if (s.phase === "done") return show("done");
  if (s.phase === "trial") {
    show("trial");
    byId("time-left").textContent = s.seconds_left === null ? "–" : Math.ceil(s.seconds_left).toString();
    byId("trial-progress").textContent = `Trial ${s.trial_number ?? ""} of ${s.total_trials}`;
    return;
  }
  if (s.phase === "rating") {
    if (choiceTrial !== s.trial_id) {
      chosen = null;
      choiceTrial = s.trial_id;
      scale.classList.add("untouched");
      scale.value = "2";
    }
    byId("rating-title").textContent = `Trial ${s.trial_number ?? ""}: how similar was it to crepitus?`;
    show("rating");
    renderRating();
    return;
  }
  if (Date.now() < savedUntil) return;
  byId("waiting-text").className = s.saved_rating !== null ? "saved" : "";
  byId("waiting-text").textContent =
    s.saved_rating !== null ? `Saved ✓ Your rating ${formatRating(s.saved_rating)} is recorded. The next trial starts soon.` : "The next trial starts soon.";
  show("waiting");
}

async function poll(): Promise<void> {
  if (!api.token) {
    show("pair");
    return;
  }
  try {
    state = await api.get<ParticipantState>("/api/participant/state");
    setNet(true);
    render();
  } catch (error) {
    if (error instanceof ApiError && error.status === 401) {
      localStorage.removeItem(TOKEN_STORE);
      api.token = null;
      state = null;
      show("pair");
      byId("pair-error").textContent = "This tablet's pairing ended. Enter a new code.";
    } else {
      setNet(false);
    }
  }
}

async function boot(): Promise<void> {
  const code = fragmentParam("code");
  if (code) {
    history.replaceState(null, "", location.pathname);
    await pair(code);
  } else {
    await poll();
  }
  if (pending()) void sendPending();
  window.setInterval(() => void poll(), 300);
}
void boot();

// Drawing the console: turns the decisions of state.ts into the page (index.html). Holds no
// state of its own beyond what the DOM shows; main.ts calls these after every change.
import type { DeviceStatus, Experiment, Session } from "../api";
import { byId, el } from "../dom";
import type { ConsoleState, TrialRow } from "./state";
import { controls, headline, linkChip, pairingLine, modelRows, paramRows, ratingBox, shownTrial, tabletsLine, trialRows } from "./state";

/** A banner message that hides itself after 6 s. */
export function flash(text: string, kind: "info" | "error" = "info"): void {
  const box = byId("message") as HTMLElement & { timer?: number };
  box.textContent = text;
  box.className = `banner ${kind === "error" ? "danger" : "info"}`;
  box.hidden = false;
  window.clearTimeout(box.timer);
  box.timer = window.setTimeout(() => (box.hidden = true), 6000);
}

/** Opens the confirmation dialog; resolves to the reason ("" if none asked) or null if cancelled. */
export function confirmDialog(text: string, askReason: boolean): Promise<string | null> {
  const dialog = byId<HTMLDialogElement>("confirm-dialog");
  const reason = byId<HTMLInputElement>("reason");
  byId("confirm-text").textContent = text;
  byId("reason-label").hidden = !askReason;
  reason.value = "";
  reason.required = askReason;
  dialog.returnValue = "";
  dialog.showModal();
  if (askReason) reason.focus();
  return new Promise((resolve) => {
    dialog.addEventListener("close", () => resolve(dialog.returnValue === "ok" ? reason.value.trim() : null), { once: true });
  });
}

function chip(id: string, text: string, state: "ok" | "warn" | "bad" | "plain" = "plain"): void {
  const node = byId(id);
  node.textContent = text;
  node.className = `chip ${state}`;
}

export function renderDevice(d: DeviceStatus): void {
  chip("dev-mode", `device: ${d.device_kind}`);
  chip("dev-conn", d.connected ? "connected" : "disconnected", d.connected ? "ok" : "bad");
  chip("dev-rate", `${d.loop_rate_hz.toFixed(0)} Hz`, d.loop_rate_hz > 900 ? "ok" : "warn");
  chip("dev-late", `late p99 ${d.lateness_p99_ms.toFixed(2)} ms`, d.lateness_p99_ms < 1 ? "ok" : "warn");
  const link = linkChip(d);
  chip("dev-link", link.text, link.state);
  chip("dev-faults", d.faults.length ? `faults: ${d.faults.join(", ")}` : "no faults", d.faults.length ? "bad" : "ok");
  byId("clear-faults").hidden = d.faults.length === 0;
  byId("estop-banner").hidden = !d.estopped;
  byId("estop").classList.toggle("latched", d.estopped);
}

export function renderServerDown(text: string): void {
  chip("dev-conn", `server: ${text}`, "bad");
}

export function renderSetup(experiments: Experiment[], sessions: Session[], open: (id: string) => void): void {
  byId<HTMLSelectElement>("experiment").replaceChildren(
    ...experiments.map((e) => el("option", { value: e.name }, `${e.title}${e.trial_count ? ` (${e.trial_count} trials)` : ""}`)),
  );
  const list = byId("sessions");
  list.replaceChildren(
    ...sessions.map((s) => {
      const button = el("button", { type: "button", class: "secondary" }, "Open");
      button.addEventListener("click", () => open(s.id));
      return el("li", {}, el("span", {}, `${s.participant} · ${s.experiment} · ${s.done_trials}/${s.total_trials} · ${s.status}`), button);
    }),
  );
  if (!sessions.length) list.append(el("li", { class: "muted" }, "none yet"));
  byId<HTMLButtonElement>("create").disabled = experiments.length === 0;
}

export function showRun(running: boolean): void {
  byId("setup").hidden = running;
  byId("run").hidden = !running;
}

function trialRow(row: TrialRow): HTMLTableRowElement {
  const quality = el("td", { class: "quality" });
  if (row.quality) {
    quality.textContent = row.quality.text;
    quality.title = row.quality.title;
    quality.classList.toggle("degraded", row.quality.degraded);
  }
  const trace = el("td", { class: "trace" });
  if (row.trace === "missing") trace.append(el("span", { class: "trace-missing" }, "trace missing"));
  if (row.trace === "download") {
    trace.append(el("button", { type: "button", class: "secondary small", "data-trace": row.id }, "CSV"));
  }
  return el("tr", { class: row.className, "data-trial": row.id }, ...row.cells.map((c) => el("td", {}, c)), quality, trace);
}

/** Redraws the trials table only when a row changed, so a button is never swapped mid-click. */
function renderTrials(rows: TrialRow[]): void {
  const body = byId("trials") as HTMLElement & { drawn?: string };
  const key = JSON.stringify(rows);
  if (body.drawn === key) return;
  body.drawn = key;
  body.replaceChildren(...rows.map(trialRow));
}

export function renderPairings(state: ConsoleState, clock: (ms: number) => string): void {
  const list = byId("paired-tablets") as HTMLElement & { drawn?: string };
  const now = Date.now();
  const lines = (state.pairings ?? []).map((p) => ({ id: p.id, text: pairingLine(p, now, clock) }));
  const key = JSON.stringify([lines, state.pairingsError]);
  if (list.drawn === key) return;
  list.drawn = key;
  list.replaceChildren(
    ...lines.map((line) =>
      el("li", {}, el("span", {}, line.text), el("button", { type: "button", class: "secondary small", "data-unpair": line.id }, "Unpair")),
    ),
  );
  if (state.pairingsError) list.append(el("li", { class: "muted" }, `Tablets could not be listed: ${state.pairingsError}`));
}

/** Draws the run view of `state.session`; `intervalsOf` gives a two-interval trial's revealed
 * stimuli (threshold sessions), null for any other trial. */
export function renderSession(
  state: ConsoleState,
  intervalsOf: (trialId: string) => [string, string][] | null = () => null,
): void {
  const s = state.session;
  if (!s) return;
  const h = headline(s);
  byId("trial-title").textContent = h.title;
  byId("trial-sub").textContent = h.sub;
  const progress = byId<HTMLProgressElement>("progress");
  progress.max = Math.max(1, s.total_trials);
  progress.value = s.done_trials;
  byId("progress-text").textContent = h.progressText;
  byId("countdown").textContent = h.countdown;
  byId("acts-on").textContent = h.actsOn;

  const c = controls(s, state.device);
  const start = byId<HTMLButtonElement>("start");
  start.disabled = c.start.disabled;
  start.title = c.start.title;
  for (const [id, disabled] of [
    ["end", c.end],
    ["interrupt", c.interrupt],
    ["repeat", c.repeat],
    ["void", c.void],
    ["save-note", c.saveNote],
  ] as const) {
    byId<HTMLButtonElement>(id).disabled = disabled;
  }

  const box = ratingBox(s);
  const ratingState = byId("rating-state");
  ratingState.textContent = box.text;
  ratingState.className = `rating-state ${box.kind}`.trim();

  const shown = shownTrial(s);
  byId("reveal").textContent = state.revealed ? "Hide parameters" : "Reveal parameters";
  const params = byId("params");
  params.hidden = !state.revealed;
  params.replaceChildren();
  const caption = byId("params-caption");
  caption.hidden = !state.revealed || !shown;
  caption.textContent = shown ? `Trial ${shown.overall_index}${shown.status === "pending" ? " (next)" : ""}` : "";
  const intervals = state.revealed && shown ? intervalsOf(shown.id) : null;
  if (intervals) { // a two-interval trial: both stimuli, not only the comparison
    for (const [name, value] of intervals) params.append(el("dt", {}, name), el("dd", {}, value));
  } else if (state.revealed && shown?.params) {
    for (const [name, value] of paramRows(shown.params)) params.append(el("dt", {}, name), el("dd", {}, value));
  } else if (state.revealed && shown?.model) { // a preset or composed model
    for (const [name, value] of modelRows(shown.model)) params.append(el("dt", {}, name), el("dd", {}, value));
  }
  if (state.revealed && shown?.case) params.append(el("dt", {}, "case"), el("dd", {}, shown.case)); // training

  const complete = s.phase === "complete";
  for (const id of ["export", "report"]) {
    byId(id).classList.toggle("primary", complete);
    byId(id).classList.toggle("secondary", !complete);
  }
  const tablets = tabletsLine(s.tablets_paired);
  byId("tablets").textContent = tablets.text;
  byId("tablets").className = `tablets ${tablets.ok ? "ok" : ""}`;
  renderTrials(trialRows(s));
}

// Experimenter console: device panel, e-stop, session setup, run view, pairing and export.
import "./style.css";
import { Api, byId, describeError, el, fragmentParam } from "./api";
import type { DeviceStatus, Experiment, Pairing, Session, Trial } from "./api";
import { LiveChart } from "./live";

const KEY_STORE = "crepitus.experimenter_key";
const SESSION_STORE = "crepitus.session";

const keyFromLink = fragmentParam("key");
if (keyFromLink) {
  localStorage.setItem(KEY_STORE, keyFromLink);
  history.replaceState(null, "", location.pathname);
}
const api = new Api(localStorage.getItem(KEY_STORE));

let session: Session | null = null;
let revealed = false;
let chart: LiveChart | null = null;
let busy = false;
let device: DeviceStatus | null = null;

function flash(text: string, kind: "info" | "error" = "info"): void {
  const box = byId("message");
  box.textContent = text;
  box.className = `banner ${kind === "error" ? "danger" : "info"}`;
  box.hidden = false;
  window.clearTimeout((box as HTMLElement & { timer?: number }).timer);
  (box as HTMLElement & { timer?: number }).timer = window.setTimeout(() => (box.hidden = true), 6000);
}

async function act(work: () => Promise<unknown>): Promise<void> {
  if (busy) return;
  busy = true;
  try {
    await work();
  } catch (error) {
    flash(describeError(error), "error");
  } finally {
    busy = false;
    await refreshSession();
  }
}

/** Opens the confirmation dialog; resolves to the reason ("" if none asked) or null if cancelled. */
function confirmDialog(text: string, askReason: boolean): Promise<string | null> {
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
    dialog.addEventListener(
      "close",
      () => resolve(dialog.returnValue === "ok" ? reason.value.trim() : null),
      { once: true },
    );
  });
}

// ---- device panel and e-stop ----------------------------------------------------------------

function chip(id: string, text: string, state: "ok" | "warn" | "bad" | "plain" = "plain"): void {
  const node = byId(id);
  node.textContent = text;
  node.className = `chip ${state}`;
}

async function refreshDevice(): Promise<void> {
  try {
    const d = await api.get<DeviceStatus>("/api/device");
    device = d;
    chip("dev-mode", `device: ${d.device_kind}`);
    chip("dev-conn", d.connected ? "connected" : "disconnected", d.connected ? "ok" : "bad");
    chip("dev-rate", `${d.loop_rate_hz.toFixed(0)} Hz`, d.loop_rate_hz > 900 ? "ok" : "warn");
    chip("dev-late", `late p99 ${d.lateness_p99_ms.toFixed(2)} ms`, d.lateness_p99_ms < 1 ? "ok" : "warn");
    chip("dev-faults", d.faults.length ? `faults: ${d.faults.join(", ")}` : "no faults", d.faults.length ? "bad" : "ok");
    byId("clear-faults").hidden = d.faults.length === 0;
    byId("estop-banner").hidden = !d.estopped;
    byId("estop").classList.toggle("latched", d.estopped);
  } catch (error) {
    chip("dev-conn", `server: ${describeError(error)}`, "bad");
  }
}

byId("estop").addEventListener("click", () => {
  // No confirmation, no busy-guard: stopping must always work at once.
  api
    .post("/api/device/estop")
    .catch((error: unknown) => flash(describeError(error), "error"))
    .finally(() => void refreshDevice().then(refreshSession));
});

byId("estop-clear").addEventListener("click", async () => {
  const answer = await confirmDialog(
    "Clear the e-stop? Check that the participant and the dummy are safe. Torque stays off until the next trial starts.",
    false,
  );
  if (answer === null) return;
  await act(() => api.post("/api/device/estop/clear", { confirm: true }));
  await refreshDevice();
});

byId("clear-faults").addEventListener("click", async () => {
  const answer = await confirmDialog("Clear the latched faults? Check the dummy first. Torque stays off until a trial starts.", false);
  if (answer === null) return;
  await act(() => api.post("/api/device/faults/clear"));
  await refreshDevice();
});

// ---- session setup --------------------------------------------------------------------------

async function loadSetup(): Promise<void> {
  const [experiments, sessions] = await Promise.all([
    api.get<Experiment[]>("/api/experiments"),
    api.get<Session[]>("/api/sessions"),
  ]);
  const select = byId<HTMLSelectElement>("experiment");
  select.replaceChildren(
    ...experiments.map((e) =>
      el("option", { value: e.name }, `${e.title}${e.trial_count ? ` (${e.trial_count} trials)` : ""}`),
    ),
  );
  const list = byId("sessions");
  list.replaceChildren(
    ...sessions.map((s) => {
      const button = el("button", { type: "button", class: "secondary" }, "Open");
      button.addEventListener("click", () => void openSession(s.id));
      return el(
        "li",
        {},
        el("span", {}, `${s.participant} · ${s.experiment} · ${s.done_trials}/${s.total_trials} · ${s.status}`),
        button,
      );
    }),
  );
  if (!sessions.length) list.append(el("li", { class: "muted" }, "none yet"));
  byId<HTMLButtonElement>("create").disabled = experiments.length === 0;
}

byId("create").addEventListener("click", () =>
  act(async () => {
    const participant = byId<HTMLInputElement>("participant").value.trim();
    const experiment = byId<HTMLSelectElement>("experiment").value;
    const created = await api.post<Session>("/api/sessions", { experiment, participant });
    await openSession(created.id);
  }),
);

async function openSession(id: string): Promise<void> {
  localStorage.setItem(SESSION_STORE, id);
  session = await api.get<Session>(`/api/sessions/${id}`);
  byId("setup").hidden = true;
  byId("run").hidden = false;
  revealed = false;
  chart ??= new LiveChart(byId("chart"), () => api.liveUrl());
  window.crepitusLive = chart; // read by benchmarks/web.py (frame rate, receipt latency)
  chart.onStatus = (text) => (byId("live-status").textContent = text);
  await newPairing();
  render();
}

byId("leave").addEventListener("click", () => {
  localStorage.removeItem(SESSION_STORE);
  session = null;
  byId("run").hidden = true;
  byId("setup").hidden = false;
  void loadSetup();
});

// ---- pairing --------------------------------------------------------------------------------

async function newPairing(): Promise<void> {
  if (!session) return;
  try {
    const pairing = await api.post<Pairing>(`/api/sessions/${session.id}/pairing`);
    byId("pair-code").textContent = `${pairing.code.slice(0, 3)} ${pairing.code.slice(3)}`;
    byId("qr").innerHTML = pairing.qr_svg;
    byId("qr").title = pairing.url;
    const until = new Date(pairing.expires_at * 1000).toLocaleTimeString();
    byId("pair-expiry").textContent = `valid until ${until}, once`;
  } catch (error) {
    flash(describeError(error), "error");
  }
}
byId("new-code").addEventListener("click", () => void newPairing());

byId("observer-link").addEventListener("click", () =>
  act(async () => {
    const made = await api.post<{ url: string }>("/api/observers");
    byId("observer-url").textContent = made.url;
  }),
);

// ---- run view -------------------------------------------------------------------------------

const sessionPath = (suffix: string) => `/api/sessions/${session?.id ?? ""}${suffix}`;

byId("start").addEventListener("click", () => act(() => api.post(sessionPath("/trials/start"))));
byId("end").addEventListener("click", () => act(() => api.post(sessionPath("/trials/end"))));

for (const [id, verb] of [
  ["interrupt", "Interrupt the running trial"],
  ["repeat", "Repeat this trial later in the set"],
  ["void", "Void this trial (its rating will not count)"],
] as const) {
  byId(id).addEventListener("click", async () => {
    const trial = targetTrial();
    if (!session || (!trial && id !== "interrupt")) return flash("no trial to act on", "error");
    const reason = await confirmDialog(`${verb}? Give a reason.`, true);
    if (reason === null) return;
    const path = id === "interrupt" ? "/trials/interrupt" : `/trials/${trial?.id ?? ""}/${id}`;
    await act(() => api.post(sessionPath(path), { reason }));
  });
}

byId("save-note").addEventListener("click", () => {
  const trial = targetTrial();
  const text = byId<HTMLTextAreaElement>("note").value.trim();
  if (!trial || !text) return flash("write a note for a trial first", "error");
  void act(async () => {
    await api.post(sessionPath(`/trials/${trial.id}/notes`), { text });
    byId<HTMLTextAreaElement>("note").value = "";
    flash("note saved");
  });
});

byId("report").addEventListener("click", () =>
  act(async () => {
    const button = byId<HTMLButtonElement>("report");
    button.disabled = true;
    button.textContent = "Analysing…";
    try {
      const made = await api.request<{ url: string; seconds: number }>("POST", "/api/report", {}, 620_000);
      const link = made.url + (api.token ? `?token=${encodeURIComponent(api.token)}` : "");
      const note = byId("report-note");
      note.replaceChildren(
        el("a", { href: link, target: "_blank", id: "report-link" }, "Open the analysis report"),
        ` (made in ${made.seconds.toFixed(1)} s)`,
      );
    } finally {
      button.disabled = false;
      button.textContent = "Analysis report";
    }
  }),
);

byId("reveal").addEventListener("click", () => {
  revealed = !revealed;
  render();
});

/** The trial the buttons act on: the running or unrated one, or else the one that ended last. */
function targetTrial(): Trial | null {
  if (!session) return null;
  const active = session.phase === "running" || session.phase === "awaiting_rating";
  if (active && session.current_trial) return session.current_trial;
  return lastEnded(session);
}

/** The trial that ended most recently (by its end time), if any. */
function lastEnded(s: Session): Trial | null {
  let best: Trial | null = null;
  for (const t of s.trials) if (t.ended_at && (!best || (best.ended_at ?? "") < t.ended_at)) best = t;
  return best;
}

function render(): void {
  if (!session) return;
  const s = session;
  const trial = s.current_trial;
  const shown = trial ?? targetTrial();
  const k = shown ? shown.overall_index : Math.min(s.done_trials + 1, s.total_trials);
  byId("trial-title").textContent = s.phase === "complete" ? "Session complete" : `Trial ${k} of ${s.total_trials}`;
  byId("trial-sub").textContent = `${s.participant} · ${s.experiment}${
    shown ? ` · set ${shown.set_index} of ${s.set_count}, #${shown.index_in_set}` : ""
  } · ${s.phase.replace("_", " ")}`;
  const progress = byId<HTMLProgressElement>("progress");
  progress.max = Math.max(1, s.total_trials);
  progress.value = s.done_trials;
  byId("progress-text").textContent = `${s.done_trials} of ${s.total_trials} done`;
  byId("countdown").textContent = s.seconds_left === null ? "–" : `${s.seconds_left.toFixed(1)} s`;
  const target = targetTrial();
  byId("acts-on").textContent = target ? `Trial ${target.overall_index} (${target.status.replace("_", " ")})` : "No trial yet";
  for (const id of ["repeat", "void", "save-note"]) byId<HTMLButtonElement>(id).disabled = !target;
  const blocked = device !== null && (device.estopped || device.faults.length > 0);
  const start = byId<HTMLButtonElement>("start");
  start.disabled = s.phase !== "idle" || blocked;
  start.title = blocked ? "Clear the e-stop or the faults first" : "";
  byId<HTMLButtonElement>("end").disabled = s.phase !== "running";
  byId<HTMLButtonElement>("interrupt").disabled = s.phase !== "running";

  const ratingBox = byId("rating-state");
  if (s.phase === "awaiting_rating") {
    ratingBox.textContent = "Awaiting rating…";
    ratingBox.className = "rating-state waiting";
  } else if (s.phase !== "running" && lastEnded(s)?.rating != null) {
    const last = lastEnded(s) as Trial;
    const voided = last.status === "voided";
    ratingBox.textContent = `Trial ${last.overall_index}: rated ${(last.rating as number).toFixed(2)}${voided ? " (voided)" : ""}`;
    ratingBox.className = `rating-state ${voided ? "" : "done"}`;
  } else {
    ratingBox.textContent = s.phase === "running" ? "Trial running" : "–";
    ratingBox.className = "rating-state";
  }

  byId("reveal").textContent = revealed ? "Hide parameters" : "Reveal parameters";
  const params = byId("params");
  params.hidden = !revealed;
  params.replaceChildren();
  const caption = byId("params-caption");
  caption.hidden = !revealed || !shown;
  caption.textContent = shown
    ? `Trial ${shown.overall_index}${shown.status === "pending" ? " (next)" : ""}`
    : "";
  if (revealed && shown?.params) {
    const p = shown.params;
    for (const [name, value, unit] of [
      ["T_k", p.T_k, "N·m"],
      ["T_smax", p.T_smax, "N·m"],
      ["J", p.J, "kg·m²"],
      ["k_r", p.k_r, "N·m/rad"],
    ] as const) {
      params.append(el("dt", {}, name), el("dd", {}, `${value} ${unit}`));
    }
  }

  const complete = s.phase === "complete";
  for (const id of ["export", "report"]) {
    byId(id).classList.toggle("primary", complete);
    byId(id).classList.toggle("secondary", !complete);
  }
  const tablets = byId("tablets");
  tablets.textContent = s.tablets_paired ? `✓ ${s.tablets_paired} tablet${s.tablets_paired > 1 ? "s" : ""} paired` : "no tablet paired yet";
  tablets.className = `tablets ${s.tablets_paired ? "ok" : ""}`;
  byId<HTMLAnchorElement>("export").href = sessionPath("/export.csv") + (api.token ? `?token=${encodeURIComponent(api.token)}` : "");
  const body = byId("trials");
  body.replaceChildren(
    ...s.trials.map((t) =>
      el(
        "tr",
        { class: t.id === trial?.id ? "current" : t.status },
        el("td", {}, String(t.overall_index)),
        el("td", {}, String(t.set_index)),
        el("td", {}, t.status.replace("_", " ")),
        el("td", {}, t.rating === null ? "" : t.rating.toFixed(2)),
      ),
    ),
  );
}

async function refreshSession(): Promise<void> {
  if (!session) return;
  try {
    session = await api.get<Session>(`/api/sessions/${session.id}`);
    render();
  } catch (error) {
    flash(describeError(error), "error");
  }
}

// ---- start ----------------------------------------------------------------------------------

async function boot(): Promise<void> {
  await refreshDevice();
  window.setInterval(() => void refreshDevice(), 1000);
  window.setInterval(() => void (busy ? null : refreshSession()), 300);
  try {
    await loadSetup();
    const remembered = localStorage.getItem(SESSION_STORE);
    if (remembered) await openSession(remembered).catch(() => localStorage.removeItem(SESSION_STORE));
  } catch (error) {
    flash(`${describeError(error)}: open the link printed by 'crepitus serve' (it carries the key)`, "error");
  }
}
void boot();

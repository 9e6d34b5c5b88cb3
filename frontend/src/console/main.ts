// Experimenter console, wiring: listeners, timers and requests. The decisions live in state.ts,
// the drawing in view.ts. Downloads and the live stream open with single-use tickets, so the
// experimenter secret never goes into a URL.
import "../style.css";
import { Api, describeError } from "../api";
import type { DeviceStatus, Experiment, ObserverLink, Pairing, ReportMade, Session, TabletPairing } from "../api";
import { byId, download, el, fragmentParam } from "../dom";
import { LiveChart } from "../live";
import { AdaptivePanel } from "./heatmap";
import { PosteriorPanel } from "./posterior";
import { initialState, targetTrial } from "./state";
import { showTrainees } from "./trainees";
import type { ConsoleState } from "./state";
import { confirmDialog, flash, renderDevice, renderPairings, renderServerDown, renderSession, renderSetup, showRun } from "./view";

const KEY_STORE = "crepitus.experimenter_key";
const SESSION_STORE = "crepitus.session";
const PAIRINGS_EVERY_MS = 5000;
const clock = (ms: number): string => new Date(ms).toLocaleTimeString();

/** Wires the console page; call once from index.html. */
export function initConsole(store: Storage = localStorage): void {
  const keyFromLink = fragmentParam("key");
  if (keyFromLink) {
    store.setItem(KEY_STORE, keyFromLink);
    history.replaceState(null, "", location.pathname);
  }
  const api = new Api(store.getItem(KEY_STORE));
  const state: ConsoleState = initialState();
  let chart: LiveChart | null = null;
  const adaptive = new AdaptivePanel(api);
  const posterior = new PosteriorPanel(api); // threshold sessions (issue 14)
  const intervalsOf = (trialId: string): [string, string][] | null => posterior.intervalsOf(trialId);
  posterior.onDrawn = () => renderSession(state, intervalsOf); // the reveal shows both stimuli
  let pairingsAt = 0;
  let pairedCount = -1;
  const sessionPath = (suffix: string): string => `/api/sessions/${state.session?.id ?? ""}${suffix}`;

  async function act(work: () => Promise<unknown>): Promise<void> {
    if (state.busy) return;
    state.busy = true;
    try {
      await work();
    } catch (error) {
      flash(describeError(error), "error");
    } finally {
      state.busy = false;
      await refreshSession();
    }
  }

  // ---- the Trainees page (training mode) -----------------------------------------------------

  byId("trainees-open").addEventListener("click", () => {
    byId("trainees").hidden = false;
    void showTrainees(api);
  });
  byId("trainees-close").addEventListener("click", () => void (byId("trainees").hidden = true));

  // ---- device panel and e-stop ------------------------------------------------------------

  async function refreshDevice(): Promise<void> {
    try {
      state.device = await api.get<DeviceStatus>("/api/device");
      renderDevice(state.device);
    } catch (error) {
      renderServerDown(describeError(error));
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

  // ---- session setup ----------------------------------------------------------------------

  async function loadSetup(): Promise<void> {
    const [experiments, sessions] = await Promise.all([api.get<Experiment[]>("/api/experiments"), api.get<Session[]>("/api/sessions")]);
    renderSetup(experiments, sessions, (id) => void openSession(id));
  }

  byId("create").addEventListener("click", () =>
    act(async () => {
      const participant = byId<HTMLInputElement>("participant").value.trim();
      const experiment = byId<HTMLSelectElement>("experiment").value;
      const mode = byId<HTMLSelectElement>("mode").value; // a case set's mode (training, issue 13)
      const created = await api.post<Session>("/api/sessions", mode ? { experiment, participant, mode } : { experiment, participant });
      await openSession(created.id);
    }),
  );

  async function openSession(id: string): Promise<void> {
    store.setItem(SESSION_STORE, id);
    state.session = await api.get<Session>(`/api/sessions/${id}`);
    state.revealed = false;
    state.pairings = null;
    pairedCount = -1;
    showRun(true);
    chart ??= new LiveChart(byId("chart"), () => api.liveUrl());
    window.crepitusLive = chart; // read by benchmarks/web.py (frame rate, receipt latency)
    chart.onStatus = (text) => (byId("live-status").textContent = text);
    await newPairing();
    renderSession(state, intervalsOf);
    void refreshPairings();
    void adaptive.open(id);
    void posterior.open(id);
  }

  byId("leave").addEventListener("click", () => {
    store.removeItem(SESSION_STORE);
    state.session = null;
    showRun(false);
    void loadSetup();
  });

  // ---- pairing and tablets ----------------------------------------------------------------

  async function newPairing(): Promise<void> {
    if (!state.session) return;
    try {
      const pairing = await api.post<Pairing>(sessionPath("/pairing"));
      byId("pair-code").textContent = `${pairing.code.slice(0, 3)} ${pairing.code.slice(3)}`;
      byId("qr").innerHTML = pairing.qr_svg;
      byId("qr").title = pairing.url;
      byId("pair-expiry").textContent = `valid until ${clock(pairing.expires_at * 1000)}, once`;
    } catch (error) {
      flash(describeError(error), "error");
    }
  }
  byId("new-code").addEventListener("click", () => void newPairing());

  async function refreshPairings(): Promise<void> {
    if (!state.session) return;
    pairingsAt = Date.now();
    try {
      state.pairings = await api.get<TabletPairing[]>(sessionPath("/pairings"));
      state.pairingsError = null;
    } catch (error) {
      state.pairings = null;
      state.pairingsError = describeError(error);
    }
    renderPairings(state, clock);
  }

  byId("paired-tablets").addEventListener("click", async (event) => {
    const button = (event.target as HTMLElement).closest<HTMLButtonElement>("[data-unpair]");
    const id = button?.dataset.unpair;
    if (!id || !state.session) return;
    const answer = await confirmDialog("Unpair this tablet? It can no longer rate until it is paired again with a new code.", false);
    if (answer === null) return;
    await act(() => api.delete(sessionPath(`/pairings/${encodeURIComponent(id)}`)));
    await refreshPairings();
  });

  byId("observer-link").addEventListener("click", () =>
    act(async () => {
      const made = await api.post<ObserverLink>("/api/observers");
      byId("observer-url").textContent = made.url;
    }),
  );

  // ---- run view ---------------------------------------------------------------------------

  byId("start").addEventListener("click", () => act(() => api.post(sessionPath("/trials/start"))));
  byId("end").addEventListener("click", () => act(() => api.post(sessionPath("/trials/end"))));

  for (const [id, verb] of [
    ["interrupt", "Interrupt the running trial"],
    ["repeat", "Repeat this trial later in the set"],
    ["void", "Void this trial (its rating will not count)"],
  ] as const) {
    byId(id).addEventListener("click", async () => {
      const trial = state.session ? targetTrial(state.session) : null;
      if (!state.session || (!trial && id !== "interrupt")) return flash("no trial to act on", "error");
      const reason = await confirmDialog(`${verb}? Give a reason.`, true);
      if (reason === null) return;
      const path = id === "interrupt" ? "/trials/interrupt" : `/trials/${trial?.id ?? ""}/${id}`;
      await act(() => api.post(sessionPath(path), { reason }));
    });
  }

  byId("save-note").addEventListener("click", () => {
    const trial = state.session ? targetTrial(state.session) : null;
    const text = byId<HTMLTextAreaElement>("note").value.trim();
    if (!trial || !text) return flash("write a note for a trial first", "error");
    void act(async () => {
      await api.post(sessionPath(`/trials/${trial.id}/notes`), { text });
      byId<HTMLTextAreaElement>("note").value = "";
      flash("note saved");
    });
  });

  byId("reveal").addEventListener("click", () => {
    state.revealed = !state.revealed;
    renderSession(state, intervalsOf);
  });

  // ---- downloads and the report, each through a single-use ticket -------------------------

  async function downloadWithTicket(path: string): Promise<void> {
    try {
      download(await api.ticketUrl(path));
    } catch (error) {
      flash(`download failed: ${describeError(error)}`, "error");
    }
  }

  byId("export").addEventListener("click", (event) => {
    event.preventDefault();
    if (state.session) void downloadWithTicket(sessionPath("/export.csv"));
  });

  byId("trials").addEventListener("click", (event) => {
    const id = (event.target as HTMLElement).closest<HTMLButtonElement>("[data-trace]")?.dataset.trace;
    if (id && state.session) void downloadWithTicket(sessionPath(`/trials/${encodeURIComponent(id)}/trace.csv`));
  });

  byId("report").addEventListener("click", () =>
    act(async () => {
      const button = byId<HTMLButtonElement>("report");
      button.disabled = true;
      button.textContent = "Analysing…";
      try {
        const made = await api.request<ReportMade>("POST", "/api/report", {}, 620_000);
        const link = el("a", { href: made.url, target: "_blank", id: "report-link" }, "Open the analysis report");
        link.addEventListener("click", (event) => {
          event.preventDefault();
          // Open the tab while the click still counts as the user's, then send it to the file.
          const tab = window.open("about:blank", "_blank");
          api.ticketUrl(made.url).then(
            (url) => (tab ? tab.location.replace(url) : window.location.assign(url)),
            (error: unknown) => {
              tab?.close();
              flash(`report failed to open: ${describeError(error)}`, "error");
            },
          );
        });
        byId("report-note").replaceChildren(link, ` (made in ${made.seconds.toFixed(1)} s)`);
      } finally {
        button.disabled = false;
        button.textContent = "Analysis report";
      }
    }),
  );

  // ---- polling ----------------------------------------------------------------------------

  async function refreshSession(): Promise<void> {
    if (!state.session) return;
    try {
      state.session = await api.get<Session>(`/api/sessions/${state.session.id}`);
      renderSession(state, intervalsOf);
      void adaptive.refresh(state.session);
      void posterior.refresh(state.session);
      const count = state.session.tablets_paired;
      if (count !== pairedCount || Date.now() - pairingsAt > PAIRINGS_EVERY_MS) {
        pairedCount = count;
        void refreshPairings();
      }
    } catch (error) {
      flash(describeError(error), "error");
    }
  }

  async function boot(): Promise<void> {
    await refreshDevice();
    window.setInterval(() => void refreshDevice(), 1000);
    window.setInterval(() => void (state.busy ? null : refreshSession()), 300);
    try {
      await loadSetup();
      const remembered = store.getItem(SESSION_STORE);
      if (remembered) await openSession(remembered).catch(() => store.removeItem(SESSION_STORE));
    } catch (error) {
      flash(`${describeError(error)}: open the link printed by 'crepitus serve' (it carries the key)`, "error");
    }
  }
  void boot();
}

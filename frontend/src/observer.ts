// Observer: a read-only live view (device state and the live plot), with a token from the
// console. The live stream opens with a single-use ticket bought with that token.
import "./style.css";
import { Api, describeError } from "./api";
import type { DeviceStatus } from "./api";
import { byId, fragmentParam } from "./dom";
import { LiveChart } from "./live";

const STORE = "crepitus.observer_token";

/** Wires the observer page; call once from observer.html. */
export function initObserver(store: Storage = localStorage): void {
  const fromLink = fragmentParam("token");
  if (fromLink) {
    store.setItem(STORE, fromLink);
    history.replaceState(null, "", location.pathname);
  }
  const api = new Api(store.getItem(STORE));
  const chart = new LiveChart(byId("chart"), () => api.liveUrl());
  chart.onStatus = (text) => (byId("live-status").textContent = text);

  async function refresh(): Promise<void> {
    try {
      const d = await api.get<DeviceStatus>("/api/device");
      byId("dev-mode").textContent = `device: ${d.device_kind}`;
      byId("dev-state").textContent = d.estopped ? "E-STOP latched" : d.in_trial ? "trial running" : "idle";
      byId("dev-state").className = `chip ${d.estopped ? "bad" : "ok"}`;
    } catch (error) {
      byId("dev-state").textContent = describeError(error);
      byId("dev-state").className = "chip bad";
    }
  }
  void refresh();
  window.setInterval(() => void refresh(), 1000);
}

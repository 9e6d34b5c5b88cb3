// Live plot of knee velocity (rad/s) and presented torque (N·m) with sticking phases shaded,
// fed by the /api/live WebSocket (its URL, with a fresh single-use ticket, comes from `url` at
// every connect). Redraws on animation frames, only when new data arrived.
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";

declare global {
  interface Window {
    crepitusLive?: LiveChart;
  }
}

export interface TelemetryMessage {
  type: "telemetry";
  t: number[];
  phi_dot: number[];
  torque: number[];
  phase: number[];
  wall_time: number[];
  dropped: number;
}

const WINDOW_S = 5;
const CAPACITY = 4000;

class Ring {
  readonly t: number[] = [];
  readonly phiDot: number[] = [];
  readonly torque: number[] = [];
  readonly phase: number[] = [];

  push(msg: TelemetryMessage): void {
    for (let i = 0; i < msg.t.length; i++) {
      const last = this.t.length ? this.t[this.t.length - 1] : -Infinity;
      if (msg.t[i] < last - 1) this.clear(); // device clock restarted
      this.t.push(msg.t[i]);
      this.phiDot.push(msg.phi_dot[i]);
      this.torque.push(msg.torque[i]);
      this.phase.push(msg.phase[i]);
    }
    const newest = this.t.length ? this.t[this.t.length - 1] : 0;
    let cut = 0;
    while (cut < this.t.length && (this.t[cut] < newest - WINDOW_S || this.t.length - cut > CAPACITY)) cut++;
    if (cut > 0) {
      for (const column of [this.t, this.phiDot, this.torque, this.phase]) column.splice(0, cut);
    }
  }

  clear(): void {
    for (const column of [this.t, this.phiDot, this.torque, this.phase]) column.length = 0;
  }
}

function stickShading(ring: Ring): uPlot.Plugin {
  return {
    hooks: {
      drawClear: (u: uPlot) => {
        const ctx = u.ctx;
        ctx.save();
        ctx.fillStyle = "rgba(255, 170, 0, 0.18)";
        const top = u.bbox.top;
        const height = u.bbox.height;
        let start: number | null = null;
        const n = ring.t.length;
        for (let i = 0; i <= n; i++) {
          const sticking = i < n && ring.phase[i] === 1;
          if (sticking && start === null) start = ring.t[i];
          if (!sticking && start !== null) {
            const end = i < n ? ring.t[i] : ring.t[n - 1];
            const x0 = u.valToPos(start, "x", true);
            const x1 = u.valToPos(end, "x", true);
            ctx.fillRect(x0, top, Math.max(1, x1 - x0), height);
            start = null;
          }
        }
        ctx.restore();
      },
    },
  };
}

export class LiveChart {
  private readonly ring = new Ring();
  private readonly plot: uPlot;
  private dirty = false;
  private socket: WebSocket | null = null;
  private closed = false;
  frames = 0;
  received = 0;
  /** Sample-to-receipt latencies in ms (last 20 000), from the controller's wall_time. */
  readonly latenciesMs: number[] = [];
  onStatus: (text: string) => void = () => {};

  constructor(
    private readonly container: HTMLElement,
    private readonly url: () => Promise<string>,
  ) {
    const options: uPlot.Options = {
      width: Math.max(300, container.clientWidth),
      height: 260,
      legend: { show: false },
      cursor: { show: false },
      scales: {
        x: { time: false },
        vel: { range: (_u, min, max) => [Math.min(min, -1), Math.max(max, 1)] },
        tq: { range: (_u, min, max) => [Math.min(min, -0.2), Math.max(max, 0.2)] },
      },
      axes: [
        { label: "t (s)" },
        { scale: "vel", label: "knee velocity φ̇ (rad/s)", stroke: "#1f5fbf" },
        { scale: "tq", side: 1, label: "torque T (N·m)", stroke: "#b3261e", grid: { show: false } },
      ],
      series: [
        {},
        { label: "φ̇ rad/s", scale: "vel", stroke: "#1f5fbf", width: 1.5, points: { show: false } },
        { label: "T N·m", scale: "tq", stroke: "#b3261e", width: 1.5, points: { show: false } },
      ],
      plugins: [stickShading(this.ring)],
    };
    this.plot = new uPlot(options, [[], [], []], container);
    new ResizeObserver(() => this.plot.setSize({ width: Math.max(300, container.clientWidth), height: 260 })).observe(
      container,
    );
    const frame = () => {
      if (this.closed) return;
      if (this.dirty) {
        this.dirty = false;
        this.plot.setData([this.ring.t, this.ring.phiDot, this.ring.torque]);
        this.frames++;
      }
      requestAnimationFrame(frame);
    };
    requestAnimationFrame(frame);
    void this.connect();
  }

  private async connect(): Promise<void> {
    if (this.closed) return;
    let url: string;
    try {
      url = await this.url();
    } catch (error) {
      this.onStatus(`reconnecting… (${error instanceof Error ? error.message : String(error)})`);
      setTimeout(() => void this.connect(), 1000);
      return;
    }
    if (this.closed) return;
    const socket = new WebSocket(url);
    this.socket = socket;
    socket.onopen = () => this.onStatus("live");
    socket.onmessage = (event: MessageEvent<string>) => {
      const now = Date.now() / 1000;
      const msg = JSON.parse(event.data) as TelemetryMessage;
      if (msg.type !== "telemetry") return;
      for (const w of msg.wall_time) this.latenciesMs.push((now - w) * 1000);
      if (this.latenciesMs.length > 20_000) this.latenciesMs.splice(0, this.latenciesMs.length - 20_000);
      this.received += msg.t.length;
      this.ring.push(msg);
      this.dirty = true;
    };
    socket.onclose = () => {
      this.onStatus("reconnecting…");
      if (!this.closed) setTimeout(() => void this.connect(), 1000);
    };
  }

  close(): void {
    this.closed = true;
    this.socket?.close();
    this.container.replaceChildren();
  }
}

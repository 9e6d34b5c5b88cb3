// The console's heat map of an adaptive session (issue 14, item 4): the surrogate's posterior
// mean or SD over two chosen parameters, the others at the incumbent, the incumbent marked with
// a cross and the presented stimuli as dots. Drawn on a <canvas>; the geometry and the colours
// are pure functions (tested in heatmap.test.ts), the wiring is `AdaptivePanel`.
// A group-mode session (issue 14, item 2) pools every participant's answers: a toggle shows this
// participant's surface (the group surface plus their offset) or the group's; this participant's
// ratings are filled dots, the others' rings.
import { Api, ApiError, describeError } from "../api";
import type { AdaptiveInfo, Session, Surface } from "../api";
import { byId, el } from "../dom";

export type Layer = "mean" | "sd";
/** Whose surface the map shows: this participant's (their offset added) or the group's. */
export type Whose = "participant" | "group";
export type Rgb = [number, number, number];

/** Margins of the plot inside the canvas, in CSS pixels (room for the axis labels). */
export const MARGIN = { left: 52, right: 12, top: 10, bottom: 34 };

// Viridis at five stops: perceptually even, readable in grey, safe for red-green blindness.
const STOPS: Rgb[] = [
  [68, 1, 84],
  [59, 82, 139],
  [33, 145, 140],
  [94, 201, 98],
  [253, 231, 37],
];

/** The colour of `t` in [0, 1] (clamped), interpolated between the viridis stops. */
export function colour(t: number): Rgb {
  const x = Math.min(1, Math.max(0, Number.isFinite(t) ? t : 0)) * (STOPS.length - 1);
  const i = Math.min(STOPS.length - 2, Math.floor(x));
  const f = x - i;
  const [a, b] = [STOPS[i], STOPS[i + 1]];
  return [0, 1, 2].map((k) => Math.round(a[k] + f * (b[k] - a[k]))) as Rgb;
}

/** The smallest and largest finite value of a grid (equal values get a unit range). */
export function range(grid: number[][]): [number, number] {
  const values = grid.flat().filter(Number.isFinite);
  if (!values.length) return [0, 1];
  const low = Math.min(...values);
  const high = Math.max(...values);
  return high > low ? [low, high] : [low, low + 1];
}

/** Where `value` lies along an axis of grid `values` (ascending), from 0 (first) to 1 (last):
 *  linear in the value, or in its logarithm on a log axis, as the grid itself is spaced. */
export function position(values: number[], value: number, scale: "linear" | "log"): number {
  const f = scale === "log" ? Math.log : (v: number) => v;
  const first = f(values[0]);
  const last = f(values[values.length - 1]);
  return last === first ? 0.5 : (f(value) - first) / (last - first);
}

/** The canvas pixel (CSS px) of the point (x, y) of `surface`, y growing upwards. */
export function pixelOf(surface: Surface, x: number, y: number, width: number, height: number): [number, number] {
  const w = width - MARGIN.left - MARGIN.right;
  const h = height - MARGIN.top - MARGIN.bottom;
  const px = MARGIN.left + position(surface.x_values, x, surface.x_scale) * w;
  const py = MARGIN.top + (1 - position(surface.y_values, y, surface.y_scale)) * h;
  return [px, py];
}

/** A number as the axis and legend show it (3 significant digits). */
export function short(value: number): string {
  return Number(value.toPrecision(3)).toString();
}

/** Draws `layer` of `surface` on `canvas`; returns the incumbent's pixel (also put on the
 *  canvas as data-incumbent-x / -y, for tests and screen readers' descriptions). */
export function drawHeatmap(canvas: HTMLCanvasElement, surface: Surface, layer: Layer): [number, number] {
  const width = canvas.clientWidth || canvas.width;
  const height = canvas.clientHeight || canvas.height;
  const ratio = window.devicePixelRatio || 1;
  canvas.width = Math.round(width * ratio);
  canvas.height = Math.round(height * ratio);
  const g = canvas.getContext("2d");
  const [ix, iy] = pixelOf(surface, surface.incumbent.stimulus[surface.x], surface.incumbent.stimulus[surface.y], width, height);
  canvas.dataset.incumbentX = ix.toFixed(1);
  canvas.dataset.incumbentY = iy.toFixed(1);
  if (!g) return [ix, iy];
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  g.clearRect(0, 0, width, height);
  const grid = layer === "mean" ? surface.mean : surface.sd;
  const [low, high] = range(grid);
  const nx = surface.x_values.length;
  const ny = surface.y_values.length;
  const w = (width - MARGIN.left - MARGIN.right) / nx;
  const h = (height - MARGIN.top - MARGIN.bottom) / ny;
  for (let j = 0; j < ny; j++) {
    for (let i = 0; i < nx; i++) {
      const [r, gg, b] = colour((grid[j][i] - low) / (high - low));
      g.fillStyle = `rgb(${r},${gg},${b})`;
      // row j = y_values[j]: drawn from the bottom up; cells overlap by a pixel to hide seams
      g.fillRect(MARGIN.left + i * w, MARGIN.top + (ny - 1 - j) * h, w + 0.6, h + 0.6);
    }
  }
  // presented stimuli: small rings (their position in the plane, whatever the third parameter);
  // pooled, this participant's filled
  g.lineWidth = 1.5;
  g.strokeStyle = "rgba(255,255,255,0.85)";
  g.fillStyle = "rgba(255,255,255,0.85)";
  for (const p of surface.presented) {
    const [px, py] = pixelOf(surface, p.x, p.y, width, height);
    g.beginPath();
    g.arc(px, py, 3.5, 0, 2 * Math.PI);
    if (surface.pooled && p.own) g.fill();
    g.stroke();
  }
  // the incumbent: a cross, black on white so it shows on every colour
  for (const [colourName, size] of [["#fff", 4], ["#000", 2]] as const) {
    g.strokeStyle = colourName;
    g.lineWidth = size;
    g.beginPath();
    g.moveTo(ix - 8, iy - 8);
    g.lineTo(ix + 8, iy + 8);
    g.moveTo(ix - 8, iy + 8);
    g.lineTo(ix + 8, iy - 8);
    g.stroke();
  }
  g.fillStyle = "#333";
  g.font = "11px system-ui, sans-serif";
  g.textAlign = "center";
  const xs = surface.x_values;
  const ys = surface.y_values;
  for (const v of [xs[0], xs[xs.length - 1]]) g.fillText(short(v), pixelOf(surface, v, ys[0], width, height)[0], height - MARGIN.bottom + 14);
  g.fillText(surface.x, MARGIN.left + (width - MARGIN.left - MARGIN.right) / 2, height - 4);
  g.textAlign = "right";
  for (const v of [ys[0], ys[ys.length - 1]]) g.fillText(short(v), MARGIN.left - 4, pixelOf(surface, xs[0], v, width, height)[1] + 4);
  g.save();
  g.translate(12, MARGIN.top + (height - MARGIN.top - MARGIN.bottom) / 2);
  g.rotate(-Math.PI / 2);
  g.textAlign = "center";
  g.fillText(surface.y, 0, 0);
  g.restore();
  return [ix, iy];
}

/** The legend line: whose surface (pooled sessions), what the colours span, and what is held
 *  where. */
export function legend(surface: Surface, layer: Layer): string {
  const [low, high] = range(layer === "mean" ? surface.mean : surface.sd);
  const held = Object.entries(surface.held).map(([s, v]) => `${s} = ${short(v)}`);
  const what = layer === "mean" ? "posterior mean rating" : "posterior SD";
  const whose = !surface.pooled ? "" : surface.of === "group" ? "group surface: " : "this participant's surface (group + their offset): ";
  const marks = surface.pooled ? "✕ incumbent, ● this participant's ratings, ○ others'" : "✕ incumbent, ○ presented";
  return `${whose}${what} ${short(low)} (dark) to ${short(high)} (bright)${held.length ? `; ${held.join(", ")} (incumbent)` : ""}; ${marks}`;
}

/** Whose surface to show for the toggle's `chosen` value, and whether the toggle is offered: only
 *  a pooled session has two (outside group mode the participant's surface is the group's). */
export function whoseShown(info: AdaptiveInfo, chosen: string): { whose: Whose; toggle: boolean } {
  if (!info.pooled) return { whose: "participant", toggle: false };
  return { whose: chosen === "group" ? "group" : "participant", toggle: true };
}

/** The surface request for two axes and whose surface. */
export function surfacePath(sessionId: string, x: string, y: string, whose: Whose, points = 24): string {
  const query = new URLSearchParams({ x, y, points: String(points), of: whose });
  return `/api/sessions/${encodeURIComponent(sessionId)}/adaptive/surface?${query.toString()}`;
}

/** What a pooled session's surrogate holds ("" outside group mode). */
export function poolLine(info: AdaptiveInfo): string {
  if (!info.pooled || !info.pool) return "";
  const { answers, participants, sessions } = info.pool;
  const plural = (n: number, word: string) => `${n} ${word}${n === 1 ? "" : "s"}`;
  return `Group mode: the surrogate holds ${plural(answers, "answer")} from ${plural(participants, "participant")} (${plural(sessions, "session")}).`;
}

/** The incumbent line: its stimulus and its mean with the 95 % credible interval; pooled, this
 *  participant's or the group's (`whose`), and what the pool holds. */
export function incumbentLine(info: AdaptiveInfo, whose: Whose = "participant"): string {
  const { whose: shown } = whoseShown(info, whose);
  const best = shown === "group" ? info.group_recommendation : info.recommendation;
  const pool = poolLine(info);
  const tail = pool ? ` ${pool}` : "";
  if (!best) return `No rating yet: the map appears after the first answer (${info.answers}/${info.budget}).${tail}`;
  const stimulus = Object.entries(best.stimulus).map(([s, v]) => `${s} ${short(v)}`).join(", ");
  const stop = info.stop_reason ? ` Stopped: ${info.stop_reason}.` : "";
  const label = !info.pooled ? "Incumbent" : shown === "group" ? "Group's incumbent" : "This participant's incumbent";
  return `${label} after ${info.answers}/${info.budget} answers: ${stimulus}; mean ${best.mean.toFixed(2)} [${best.lower.toFixed(2)}, ${best.upper.toFixed(2)}], P(within tolerance of the best) ${best.probability_best.toFixed(2)}.${stop}${tail}`;
}

/** The console's adaptive card: shown for adaptive sessions, redrawn when an answer arrives or
 *  the axes change. */
export class AdaptivePanel {
  private info: AdaptiveInfo | null = null;
  private drawnKey = "";
  private busy = false;
  private again = false; // a change came while drawing: draw once more afterwards

  constructor(private readonly api: Api) {
    for (const id of ["heat-x", "heat-y", "heat-layer", "heat-whose"]) byId(id).addEventListener("change", () => void this.redraw(true));
  }

  /** Called when a session is opened: adaptive sessions show the card, grid ones hide it. */
  async open(sessionId: string): Promise<void> {
    this.info = null;
    this.drawnKey = "";
    byId("adaptive-card").hidden = true;
    try {
      this.info = await this.api.get<AdaptiveInfo>(`/api/sessions/${sessionId}/adaptive`);
    } catch (error) {
      if (error instanceof ApiError && error.status === 404) return; // a grid session
      byId("heat-note").textContent = describeError(error);
      return;
    }
    const symbols = this.info.parameters.map((p) => p.symbol);
    for (const [id, chosen] of [["heat-x", symbols[1] ?? symbols[0]], ["heat-y", symbols[2] ?? symbols[0]]] as const) {
      byId<HTMLSelectElement>(id).replaceChildren(...symbols.map((s) => el("option", { value: s }, s)));
      byId<HTMLSelectElement>(id).value = chosen;
    }
    byId("adaptive-card").hidden = false;
    await this.redraw(true, sessionId);
  }

  /** Called after every session poll: redraws once per new answer. */
  async refresh(session: Session): Promise<void> {
    if (!this.info || this.busy) return;
    if (this.drawnKey.startsWith(`${session.id}:${session.done_trials}:`)) return;
    await this.redraw(false, session.id, session.done_trials);
  }

  private async redraw(force: boolean, sessionId?: string, answers?: number): Promise<void> {
    const id = sessionId ?? this.drawnKey.split(":")[0];
    if (!this.info || !id) return;
    if (this.busy) {
      this.again = this.again || force;
      return;
    }
    const x = byId<HTMLSelectElement>("heat-x").value;
    const y = byId<HTMLSelectElement>("heat-y").value;
    const layer = byId<HTMLSelectElement>("heat-layer").value as Layer;
    const chosen = byId<HTMLSelectElement>("heat-whose").value;
    const key = `${id}:${answers ?? this.info.answers}:${x}:${y}:${layer}:${chosen}`;
    if (!force && key === this.drawnKey) return;
    this.busy = true;
    try {
      this.info = await this.api.get<AdaptiveInfo>(`/api/sessions/${id}/adaptive`);
      const { whose, toggle } = whoseShown(this.info, chosen);
      byId("heat-whose-label").hidden = !toggle;
      byId("heat-incumbent").textContent = incumbentLine(this.info, whose);
      const canvas = byId<HTMLCanvasElement>("heatmap");
      if (x === y) {
        byId("heat-note").textContent = "Choose two different parameters.";
      } else if (this.info.answers > 0) {
        const surface = await this.api.get<Surface>(surfacePath(id, x, y, whose));
        drawHeatmap(canvas, surface, layer);
        canvas.hidden = false;
        canvas.dataset.answers = String(surface.answers);
        byId("heat-note").textContent = legend(surface, layer);
      } else {
        canvas.hidden = true;
        byId("heat-note").textContent = "";
      }
      this.drawnKey = `${id}:${this.info.answers}:${x}:${y}:${layer}:${chosen}`;
    } catch (error) {
      byId("heat-note").textContent = `heat map: ${describeError(error)}`;
    } finally {
      this.busy = false;
    }
    if (this.again) {
      this.again = false;
      await this.redraw(true, id);
    }
  }
}

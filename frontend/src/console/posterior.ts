// The console's view of a threshold session (issue 14, item 4): the QUEST+ posterior over the
// threshold α (x, log-spaced) × the slope β (y) as a heat map with the posterior-mean estimate
// marked by a cross, the threshold's 95 % interval, and the trial history (Δ, order, answer).
// Geometry and text are pure functions (posterior.test.ts); `PosteriorPanel` is the wiring.
import { Api, ApiError, describeError } from "../api";
import type { Session } from "../api";
import type { components } from "../api-schema";
import { byId, el } from "../dom";
import { MARGIN, colour, position, range, short } from "./heatmap";

export type Posterior = components["schemas"]["PosteriorOut"];

/** The canvas pixel (CSS px) of (threshold, slope), y growing upwards. */
export function posteriorPixel(p: Posterior, threshold: number, slope: number, width: number, height: number): [number, number] {
  const w = width - MARGIN.left - MARGIN.right;
  const h = height - MARGIN.top - MARGIN.bottom;
  const clampedT = Math.min(p.thresholds[p.thresholds.length - 1], Math.max(p.thresholds[0], threshold));
  const clampedS = Math.min(p.slopes[p.slopes.length - 1], Math.max(p.slopes[0], slope));
  return [
    MARGIN.left + position(p.thresholds, clampedT, "log") * w,
    MARGIN.top + (1 - position(p.slopes, clampedS, "linear")) * h,
  ];
}

/** The estimate line: threshold with its 95 % interval and unit, slope, answers, stop. */
export function estimateLine(p: Posterior): string {
  const e = p.estimate;
  const head = `${p.parameter} threshold (Δ above ${short(p.reference)} ${p.unit}) after ${p.answers}/${p.budget} answers`;
  const stop = p.stop_reason ? ` Stopped: ${p.stop_reason}.` : "";
  return `${head}: ${short(e.threshold)} ${p.unit} [${short(e.lower)}, ${short(e.upper)}], slope ${short(e.slope)}.${stop}`;
}

/** One line per answered trial: number, Δ, which interval held the comparison, the answer. */
export function historyLines(p: Posterior): string[] {
  return p.history.map(
    (h, i) =>
      `${i + 1}. Δ ${short(h.difference)} ${p.unit}, comparison ${h.comparison_first ? "first" : "second"}, answered ${h.chosen} ${h.correct ? "✓" : "✗"}`,
  );
}

export type IntervalTrial = Posterior["trials"][number];

const UNITS: { [symbol: string]: string } = { T_k: "N·m", T_smax: "N·m", J: "kg·m²", k_r: "N·m/rad" };

function valueText(symbol: string, value: number): string {
  const unit = UNITS[symbol];
  return unit ? `${short(value)} ${unit}` : short(value);
}

/** The revealed stimuli of a two-interval trial: each interval's value of the parameter under
 * test, which of them is the comparison, Δ, and the parameters both intervals share. */
export function intervalRows(trial: IntervalTrial, parameter: string): [string, string][] {
  const role = (comparison: boolean): string => (comparison ? "comparison" : "reference");
  const rows: [string, string][] = [
    ["first", `${parameter} = ${valueText(parameter, trial.first[parameter])} (${role(trial.comparison_first)})`],
    ["pause", "zero current"],
    ["second", `${parameter} = ${valueText(parameter, trial.second[parameter])} (${role(!trial.comparison_first)})`],
    ["Δ", valueText(parameter, trial.difference)],
  ];
  const shared = Object.keys(trial.first)
    .filter((symbol) => symbol !== parameter)
    .map((symbol) => `${symbol} = ${valueText(symbol, trial.first[symbol])}`);
  if (shared.length) rows.push(["both", shared.join(", ")]);
  return rows;
}

/** Draws the posterior on `canvas`; returns the estimate's pixel (also on data-estimate-x/-y). */
export function drawPosterior(canvas: HTMLCanvasElement, p: Posterior): [number, number] {
  const width = canvas.clientWidth || canvas.width;
  const height = canvas.clientHeight || canvas.height;
  const ratio = window.devicePixelRatio || 1;
  canvas.width = Math.round(width * ratio);
  canvas.height = Math.round(height * ratio);
  const [ex, ey] = posteriorPixel(p, p.estimate.threshold, p.estimate.slope, width, height);
  canvas.dataset.estimateX = ex.toFixed(1);
  canvas.dataset.estimateY = ey.toFixed(1);
  canvas.dataset.answers = String(p.answers);
  const g = canvas.getContext("2d");
  if (!g) return [ex, ey];
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  g.clearRect(0, 0, width, height);
  const [low, high] = range(p.posterior);
  const nx = p.thresholds.length;
  const ny = p.slopes.length;
  const w = (width - MARGIN.left - MARGIN.right) / nx;
  const h = (height - MARGIN.top - MARGIN.bottom) / ny;
  for (let j = 0; j < ny; j++) {
    for (let i = 0; i < nx; i++) {
      const [r, gg, b] = colour((p.posterior[j][i] - low) / (high - low));
      g.fillStyle = `rgb(${r},${gg},${b})`;
      g.fillRect(MARGIN.left + i * w, MARGIN.top + (ny - 1 - j) * h, w + 0.6, h + 0.6);
    }
  }
  for (const [colourName, size] of [["#fff", 4], ["#000", 2]] as const) {
    g.strokeStyle = colourName;
    g.lineWidth = size;
    g.beginPath();
    g.moveTo(ex - 8, ey - 8);
    g.lineTo(ex + 8, ey + 8);
    g.moveTo(ex - 8, ey + 8);
    g.lineTo(ex + 8, ey - 8);
    g.stroke();
  }
  g.fillStyle = "#333";
  g.font = "11px system-ui, sans-serif";
  g.textAlign = "center";
  const ts = p.thresholds;
  const ss = p.slopes;
  for (const v of [ts[0], ts[ts.length - 1]]) g.fillText(short(v), posteriorPixel(p, v, ss[0], width, height)[0], height - MARGIN.bottom + 14);
  g.fillText(`threshold Δ${p.parameter} [${p.unit}] (log)`, MARGIN.left + (width - MARGIN.left - MARGIN.right) / 2, height - 4);
  g.textAlign = "right";
  for (const v of [ss[0], ss[ss.length - 1]]) g.fillText(short(v), MARGIN.left - 4, posteriorPixel(p, ts[0], v, width, height)[1] + 4);
  g.save();
  g.translate(12, MARGIN.top + (height - MARGIN.top - MARGIN.bottom) / 2);
  g.rotate(-Math.PI / 2);
  g.textAlign = "center";
  g.fillText("slope β", 0, 0);
  g.restore();
  return [ex, ey];
}

/** The console's threshold card: shown for threshold sessions, redrawn after each answer and
 * whenever a trial is added (the next trial is planned after the answer commits). */
export class PosteriorPanel {
  private sessionId: string | null = null;
  private drawn = -1;
  private drawnTrials = -1;
  private busy = false;
  private last: Posterior | null = null;
  /** Called after each draw (the console redraws the reveal with the new trials). */
  onDrawn: () => void = () => {};

  constructor(private readonly api: Api) {}

  /** The reveal's rows for a trial of the open threshold session; null for any other trial. */
  intervalsOf(trialId: string): [string, string][] | null {
    const p = this.last;
    const trial = p?.trials.find((t) => t.trial_id === trialId);
    return p && trial ? intervalRows(trial, p.parameter) : null;
  }

  /** Called when a session is opened: threshold sessions show the card, others hide it. */
  async open(sessionId: string): Promise<void> {
    this.sessionId = null;
    this.drawn = -1;
    this.drawnTrials = -1;
    this.last = null;
    byId("posterior-card").hidden = true;
    try {
      await this.draw(sessionId);
    } catch (error) {
      if (error instanceof ApiError && error.status === 404) return; // not a threshold session
      byId("posterior-note").textContent = describeError(error);
      return;
    }
    this.sessionId = sessionId;
    byId("posterior-card").hidden = false;
  }

  /** Called after every session poll: redraws once per new answer. */
  async refresh(session: Session): Promise<void> {
    if (this.sessionId !== session.id || this.busy) return;
    if (session.done_trials === this.drawn && session.trials.length === this.drawnTrials) return;
    this.busy = true;
    try {
      await this.draw(session.id);
      this.drawnTrials = session.trials.length;
    } catch (error) {
      byId("posterior-note").textContent = `posterior: ${describeError(error)}`;
    } finally {
      this.busy = false;
    }
  }

  private async draw(sessionId: string): Promise<void> {
    const p = await this.api.get<Posterior>(`/api/sessions/${sessionId}/adaptive/posterior`);
    drawPosterior(byId<HTMLCanvasElement>("posterior-map"), p);
    byId("posterior-note").textContent = `posterior P(threshold, slope): dark low, bright high; ✕ estimate. Question: ${p.question}`;
    byId("posterior-estimate").textContent = estimateLine(p);
    byId("posterior-history").replaceChildren(...historyLines(p).map((line) => el("li", {}, line)));
    this.drawn = p.answers;
    this.last = p;
    this.onDrawn();
  }
}

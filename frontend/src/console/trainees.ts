// The instructor's Trainees page (issue 13): per trainee accuracy per symptom with its 95 %
// interval, confusion matrices, weighted kappa, time per case and the learning curve across
// sessions, and the class's cases ranked by how often they are confused. Everything comes from
// GET /api/trainees (the analysis package's statistics on the store's answers).
import type { components } from "../api-schema";
import { Api, describeError } from "../api";
import { byId, el } from "../dom";
import "../questions.css";

type Schemas = components["schemas"];
type TraineesOut = Schemas["TraineesOut"];
type Trainee = Schemas["TraineeOut"];
type Proportion = Schemas["ProportionOut"];
const SVG = "http://www.w3.org/2000/svg";

const pct = (rate: number | null | undefined): string => (rate === null || rate === undefined ? "–" : `${Math.round(rate * 100)} %`);

/** "69 % (60–76 %)", the rate and its Wilson interval. */
export function withInterval(p: Proportion): string {
  if (p.n === 0) return "–";
  return `${pct(p.rate)} (${pct(p.ci95_low).replace(" %", "")}–${pct(p.ci95_high)})`;
}

function table(head: string[], rows: (string | number)[][], attrs: Record<string, string> = {}): HTMLTableElement {
  return el("table", { class: "data", ...attrs },
    el("thead", {}, el("tr", {}, ...head.map((h) => el("th", {}, h)))),
    el("tbody", {}, ...rows.map((r) => el("tr", {}, ...r.map((c) => el("td", {}, String(c)))))),
  );
}

function curve(trainee: Trainee): SVGSVGElement {
  const svg = document.createElementNS(SVG, "svg");
  svg.setAttribute("viewBox", "0 0 320 140");
  svg.setAttribute("class", "curve");
  svg.setAttribute("role", "img");
  svg.setAttribute("aria-label", `learning curve of ${trainee.participant}`);
  const points = trainee.curve;
  const last = Math.max(2, ...points.map((p) => p.session_index));
  const x = (s: number): number => 30 + ((s - 1) / (last - 1)) * 270;
  const y = (r: number): number => 120 - r * 100;
  const add = (tag: string, attrs: Record<string, string>, text?: string): void => {
    const node = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
    if (text) node.textContent = text;
    svg.append(node);
  };
  add("line", { x1: "30", y1: "120", x2: "300", y2: "120", class: "axis" });
  add("line", { x1: "30", y1: "20", x2: "30", y2: "120", class: "axis" });
  add("text", { x: "0", y: "24" }, "100 %");
  add("text", { x: "8", y: "124" }, "0");
  add("polyline", { points: points.map((p) => `${x(p.session_index)},${y(p.rate)}`).join(" "), class: "line" });
  for (const p of points) {
    add("circle", { cx: String(x(p.session_index)), cy: String(y(p.rate)), r: "4", class: "dot" });
    add("text", { x: String(x(p.session_index) - 4), y: "136" }, String(p.session_index));
  }
  return svg;
}

function renderTrainee(trainee: Trainee): HTMLElement {
  const confusions = trainee.confusion.map((c) =>
    el("div", { class: "confusion", "data-question": c.question },
      el("h4", {}, `Confusion: ${c.question} (rows truth, columns answer)`),
      table(["truth \\ answer", ...c.levels], c.matrix.map((row, i) => [c.levels[i], ...row]), { "data-confusion": c.question }),
    ),
  );
  const kappas = trainee.weighted_kappa.map((k) =>
    el("p", { "data-kappa": k.question },
      k.skipped_reason ? `Weighted kappa (${k.question}): ${k.skipped_reason}` :
        `Weighted kappa (${k.question}, n = ${k.n}): linear ${k.linear?.toFixed(2)}, quadratic ${k.quadratic?.toFixed(2)}`),
  );
  return el("div", { class: "trainee", id: "trainee-detail", "data-trainee": trainee.participant },
    el("h3", {}, `Trainee ${trainee.participant}`),
    table(["question", "truth", "answers", "right", "accuracy (95 % CI)"],
      trainee.per_truth.map((t) => [t.question, t.truth, t.n, t.correct, withInterval(t)]), { id: "per-truth" }),
    ...confusions,
    ...kappas,
    el("h4", {}, "Learning curve (accuracy per session)"),
    curve(trainee),
  );
}

/** Fills #trainees from the server; `select` picks the trainee shown in detail. */
export async function showTrainees(api: Api, select: string | null = null): Promise<void> {
  const box = byId("trainees-body");
  box.replaceChildren(el("p", { class: "muted" }, "Loading…"));
  let data: TraineesOut;
  try {
    data = await api.get<TraineesOut>("/api/trainees");
  } catch (error) {
    box.replaceChildren(el("p", { class: "error" }, describeError(error)));
    return;
  }
  if (!data.trainees.length) {
    box.replaceChildren(el("p", { class: "muted" }, "No practice or exam answers yet."));
    return;
  }
  const chosen = data.trainees.find((t) => t.participant === select) ?? data.trainees[0];
  const list = table(["trainee", "sessions", "accuracy (95 % CI)", "time per case"],
    data.trainees.map((t) => [t.participant, t.sessions, withInterval(t.accuracy),
      t.seconds_per_case === null ? "–" : `${t.seconds_per_case.toFixed(1)} s`]), { id: "trainee-list" });
  list.querySelectorAll("tbody tr").forEach((row, i) => {
    row.classList.add("clickable");
    row.addEventListener("click", () => void showTrainees(api, data.trainees[i].participant));
  });
  const cases = table(["case", "question", "truth", "answers", "wrong", "most given wrong"],
    data.cases.map((c) => [c.case, c.question, c.truth, c.n, pct(c.wrong_rate), c.most_given_wrong ?? "–"]), { id: "confused-cases" });
  box.replaceChildren(list, renderTrainee(chosen), el("h3", {}, "Class: cases by how often they are confused"), cases);
}

// Training mode on the participant's screen (issue 13): the trial's questions (choice and grade
// buttons, a two-thumb range slider over a drawing of the knee's range, direction, a note, a
// rating), the practice feedback after each case and the score at the end, all from the
// server's state. Submitted answers are kept in localStorage with their idempotency key and
// re-sent until the server acknowledges them (as ratings are, participant/pending.ts), so a
// reload or a lost network loses nothing and the server stores them once. The truth is shown
// only when the state carries it: never during an exam.
import "../questions.css";
import { Api, describeError } from "../api";
import type { ParticipantState } from "../api";
import { byId, el } from "../dom";
import { newIdempotencyKey, retryDelayS } from "../rating";
import { arcPath, arcPoint, degrees, missing, scoreLine, show, submission, verdict } from "../questions";
import type { Answer, Answers, Question, Training } from "../questions";
import { afterFailure, resendOnceReachable } from "./pending";
import type { KeyStore } from "./pending";

const PREFIX = "crepitus.pending_answers.";
const SVG = "http://www.w3.org/2000/svg";

interface PendingAnswers {
  session_id: string;
  trial_id: string;
  answers: Answers;
  idempotency_key: string;
  confirmed_at: number;
}

function keyOf(sessionId: string, trialId: string): string {
  return `${PREFIX}${sessionId}.${trialId}`;
}

function pendingOf(store: KeyStore, sessionId: string): PendingAnswers[] {
  const found: PendingAnswers[] = [];
  for (let i = 0; i < store.length; i++) {
    const key = store.key(i);
    if (!key?.startsWith(`${PREFIX}${sessionId}.`)) continue;
    try {
      found.push(JSON.parse(store.getItem(key) ?? "") as PendingAnswers);
    } catch {
      store.removeItem(key);
    }
  }
  return found.sort((a, b) => a.confirmed_at - b.confirmed_at);
}

export interface TrainingHooks {
  show(screen: "questions" | "waiting" | "done"): void;
  setNet(ok: boolean): void;
  unpaired(): void;
  poll(): Promise<void>;
}

export interface TrainingScreen {
  /** Renders a training state's rating, waiting or done screen; false when not training's. */
  render(s: ParticipantState): boolean;
  /** Sends the kept answers of `sessionId` (after a poll, pairing or the network coming back). */
  resend(sessionId: string | null): void;
}

export function initTraining(api: Api, store: KeyStore, hooks: TrainingHooks): TrainingScreen {
  let formTrial: string | null = null;
  let answers: Answers = {};
  let questions: Question[] = [];
  let sending = false;
  let sendError: unknown = null;
  let wake: (() => void) | null = null;
  let current: ParticipantState | null = null;
  let againOf: string | null = null; // the answered trial whose case comes again next

  // ---- the form -----------------------------------------------------------------------------

  function setAnswer(id: string, value: Answer): void {
    answers[id] = value;
    refresh();
  }

  function buttons(q: Question): HTMLElement {
    const row = el("div", { class: "options", role: "group", "aria-label": q.prompt });
    for (const option of q.options) {
      const button = el("button", { type: "button", class: "option", "data-option": option, "aria-pressed": "false" }, option);
      button.addEventListener("click", () => setAnswer(q.id, option));
      row.append(button);
    }
    return row;
  }

  function rangeWidget(q: Question): HTMLElement {
    const lo = q.min ?? 0;
    const hi = q.max ?? 2;
    const svg = document.createElementNS(SVG, "svg");
    svg.setAttribute("viewBox", "0 0 240 200");
    svg.setAttribute("class", "knee");
    svg.setAttribute("aria-hidden", "true");
    const cx = 150, cy = 60, r = 110;
    const part = (tag: string, attrs: Record<string, string>): SVGElement => {
      const node = document.createElementNS(SVG, tag);
      for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
      svg.append(node);
      return node;
    };
    part("line", { x1: String(cx), y1: String(cy), x2: String(cx + 85), y2: String(cy - 25), class: "thigh" });
    part("path", { d: arcPath(lo, hi, cx, cy, r), class: "range-all" });
    const chosen = part("path", { d: "", class: "range-chosen" });
    const shankLo = part("line", { x1: String(cx), y1: String(cy), class: "shank" });
    const shankHi = part("line", { x1: String(cx), y1: String(cy), class: "shank" });
    part("circle", { cx: String(cx), cy: String(cy), r: "7", class: "joint" });
    const inputs = [lo, hi].map((start, i) => {
      const input = el("input", {
        type: "range", class: "scale dual", id: `q-${q.id}-${i === 0 ? "lo" : "hi"}`,
        min: String(lo), max: String(hi), step: "0.01", value: String(start),
        "aria-label": `${q.prompt}: ${i === 0 ? "start" : "end"} of the range`,
      });
      return input;
    });
    const label = el("div", { class: "range-label", id: `q-${q.id}-label` }, "Move both ends to where you felt it");
    const draw = (): void => {
      const a = Number(inputs[0].value);
      const b = Number(inputs[1].value);
      const [from, to] = a <= b ? [a, b] : [b, a];
      chosen.setAttribute("d", arcPath(from, to, cx, cy, r));
      for (const [line, angle] of [[shankLo, from], [shankHi, to]] as const) {
        const [x, y] = arcPoint(angle, cx, cy, r);
        line.setAttribute("x2", x.toFixed(1));
        line.setAttribute("y2", y.toFixed(1));
      }
    };
    for (const input of inputs) {
      input.addEventListener("input", () => {
        const a = Number(inputs[0].value);
        const b = Number(inputs[1].value);
        label.textContent = `${degrees(Math.min(a, b))} to ${degrees(Math.max(a, b))}`;
        svg.classList.add("touched");
        setAnswer(q.id, [a, b]);
        draw();
      });
    }
    draw();
    return el("div", { class: "range-widget" }, svg, el("div", { class: "dual-track" }, ...inputs), label);
  }

  function ratingWidget(q: Question, s: ParticipantState): HTMLElement {
    const input = el("input", {
      type: "range", class: "scale untouched", id: `q-${q.id}-scale`, min: String(s.scale.min),
      max: String(s.scale.max), step: String(s.scale.step), "aria-label": q.prompt,
    });
    const value = el("div", { class: "q-rating-value", id: `q-${q.id}-value` }, "?");
    input.addEventListener("input", () => {
      input.classList.remove("untouched");
      value.textContent = Number(input.value).toFixed(s.scale.decimals);
      setAnswer(q.id, Number(Number(input.value).toFixed(s.scale.decimals)));
    });
    return el("div", {}, value, input);
  }

  function buildForm(s: ParticipantState, training: Training): void {
    questions = training.questions;
    answers = {};
    layOut(s);
    // A case felt again (practice): its answers are the truth, filled in for the trainee.
    for (const truth of training.again_truth ?? []) {
      if (truth.truth === null) continue;
      answers[truth.question_id] = truth.truth;
      if (Array.isArray(truth.truth)) {
        byId<HTMLInputElement>(`q-${truth.question_id}-lo`).value = String(truth.truth[0]);
        byId<HTMLInputElement>(`q-${truth.question_id}-hi`).value = String(truth.truth[1]);
        byId<HTMLInputElement>(`q-${truth.question_id}-hi`).dispatchEvent(new Event("input"));
      }
    }
  }

  function layOut(s: ParticipantState): void {
    const form = byId("question-list");
    form.replaceChildren(
      ...questions.map((q) => {
        let widget: HTMLElement;
        if (q.type === "range") widget = rangeWidget(q);
        else if (q.type === "text") {
          const area = el("textarea", { id: `q-${q.id}-text`, maxlength: "2000", rows: "2", "aria-label": q.prompt });
          area.addEventListener("input", () => setAnswer(q.id, area.value));
          widget = area;
        } else if (q.type === "rating") widget = ratingWidget(q, s);
        else widget = buttons(q);
        const optional = q.required ? "" : " (optional)";
        return el("fieldset", { class: "question", "data-question": q.id, "data-type": q.type },
          el("legend", {}, q.prompt + optional), widget);
      }),
    );
  }

  function refresh(): void {
    for (const q of questions) {
      for (const button of document.querySelectorAll<HTMLButtonElement>(`[data-question="${q.id}"] button.option`)) {
        button.setAttribute("aria-pressed", String(answers[q.id] === button.dataset.option));
      }
    }
    const saving = current?.trial_id ? store.getItem(keyOf(current.session_id, current.trial_id)) !== null : false;
    const left = missing(questions, answers);
    const submit = byId<HTMLButtonElement>("answers-submit");
    submit.disabled = saving || left.length > 0;
    byId("answers-hint").textContent = saving ? "" : left.length ? `Still to answer: ${left.length}` : "";
    for (const input of byId("question-list").querySelectorAll<HTMLInputElement | HTMLButtonElement | HTMLTextAreaElement>("input, button, textarea")) {
      input.disabled = saving;
    }
    if (saving && !sending) byId("answers-state").textContent = "Saving…";
  }

  byId("answers-submit").addEventListener("click", () => {
    if (!current?.trial_id || missing(questions, answers).length) return;
    const item: PendingAnswers = {
      session_id: current.session_id,
      trial_id: current.trial_id,
      answers: submission(questions, answers),
      idempotency_key: newIdempotencyKey(),
      confirmed_at: Date.now(),
    };
    store.setItem(keyOf(item.session_id, item.trial_id), JSON.stringify(item));
    byId("answers-state").className = "save-state";
    refresh();
    void send(item.session_id);
  });

  // ---- sending ------------------------------------------------------------------------------

  async function send(sessionId: string): Promise<void> {
    if (sending) return;
    sending = true;
    try {
      for (let attempt = 0; api.token; ) {
        const item = pendingOf(store, sessionId)[0];
        if (!item) return;
        try {
          await api.post("/api/participant/answers", {
            trial_id: item.trial_id, answers: item.answers, idempotency_key: item.idempotency_key,
          });
          store.removeItem(keyOf(item.session_id, item.trial_id));
          attempt = 0;
          sendError = null;
          hooks.setNet(true);
          await hooks.poll();
        } catch (error) {
          const next = afterFailure(error);
          if (next === "pair") return hooks.unpaired();
          if (next === "refused") {
            store.removeItem(keyOf(item.session_id, item.trial_id));
            byId("answers-state").textContent = `Not saved: ${describeError(error)}`;
            byId("answers-state").className = "save-state error";
            formTrial = null; // the form is laid out afresh for the trial the server awaits
            await hooks.poll();
            continue;
          }
          hooks.setNet(false);
          sendError = error;
          byId("answers-state").textContent = "Saving… (retrying)";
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

  // ---- feedback and score -------------------------------------------------------------------

  byId("again").addEventListener("click", () => {
    const trialId = current?.training?.answered_trial_id;
    if (!trialId) return;
    byId<HTMLButtonElement>("again").disabled = true;
    api
      .post("/api/participant/again", { trial_id: trialId })
      .then(() => {
        againOf = trialId;
        byId("again").hidden = true;
        return hooks.poll();
      })
      .catch((error: unknown) => void (byId("waiting-text").textContent = `Not possible: ${describeError(error)}`))
      .finally(() => void (byId<HTMLButtonElement>("again").disabled = false));
  });

  /** The truth of a case felt again, on the trial screen and again above its filled-in answers. */
  function renderAgainTruth(training: Training, into: string): void {
    const box = byId(into);
    const truths = (training.again_truth ?? []).filter((t) => t.truth !== null);
    box.hidden = truths.length === 0;
    box.replaceChildren(
      ...(truths.length
        ? [el("h2", {}, "Feel it again: the answer is"),
           ...truths.map((t) => el("div", { class: "result", "data-truth": t.question_id },
             el("div", { class: "result-prompt" }, t.prompt), el("strong", { class: "truth" }, show(t.truth))))]
        : []),
    );
  }

  function renderFeedback(training: Training, into: string): void {
    const box = byId(into);
    const results = training.feedback ?? [];
    box.hidden = results.length === 0;
    if (!results.length) return box.replaceChildren();
    box.replaceChildren(
      el("h2", {}, `Case ${training.feedback_trial_number ?? ""}: the answer`),
      ...results
        .filter((r) => r.type !== "text")
        .map((r) =>
          el("div", { class: `result ${r.correct === null ? "" : r.correct ? "right" : "wrong"}`, "data-result": r.question_id },
            el("div", { class: "result-prompt" }, r.prompt),
            el("div", {}, "You: ", el("strong", {}, show(r.answer))),
            el("div", {}, "Truth: ", el("strong", { class: "truth" }, show(r.truth))),
            el("div", { class: "verdict" }, verdict(r)),
          ),
        ),
    );
  }

  function renderScore(training: Training, into: string): void {
    const box = byId(into);
    const scores = training.score ?? [];
    box.hidden = scores.length === 0;
    box.replaceChildren(
      ...(scores.length ? [el("h2", {}, "Your score"), el("ul", {}, ...scores.map((s) => el("li", { "data-score": s.type }, scoreLine(s))))] : []),
    );
  }

  return {
    render(s: ParticipantState): boolean {
      const training = s.training;
      if (!training) return false;
      current = s;
      if (s.phase === "rating") {
        if (formTrial !== s.trial_id) {
          formTrial = s.trial_id;
          buildForm(s, training);
          renderAgainTruth(training, "again-answer");
          if (byId("answers-state").className !== "save-state error") byId("answers-state").textContent = "";
        }
        byId("questions-title").textContent = `Case ${s.trial_number ?? ""} of ${s.total_trials}`;
        hooks.show("questions");
        refresh();
        return true;
      }
      if (s.phase === "waiting") {
        const answered = training.answered_trial_id !== null;
        byId("waiting-text").className = answered ? "saved" : "";
        byId("waiting-text").textContent =
          againOf !== null && againOf === training.answered_trial_id
            ? "The case comes again next, with its answer shown."
            : answered ? "Saved ✓ Your answers are recorded. The next case starts soon." : "The next case starts soon.";
        renderFeedback(training, "feedback");
        byId("again").hidden = !training.can_feel_again;
        hooks.show("waiting");
        return true;
      }
      if (s.phase === "done") {
        renderFeedback(training, "done-feedback"); // practice: the last case's answer too
        renderScore(training, "score");
        hooks.show("done");
        return true;
      }
      byId("feedback").hidden = true;
      renderAgainTruth(training, "again-truth"); // the trial screen: the truth of a case felt again
      return false;
    },
    resend(sessionId: string | null): void {
      if (!sessionId) return;
      if (pendingOf(store, sessionId).length && !sending) void send(sessionId);
      else if (resendOnceReachable(sendError)) wake?.();
    },
  };
}

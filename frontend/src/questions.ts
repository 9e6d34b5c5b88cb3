// Training mode's questions (issue 13): pure helpers of the participant's question screen —
// what an answer looks like, whether a form is complete, how answers and truths read, and the
// geometry of the knee-range drawing. The widgets are in participant/training.ts; everything a
// question offers comes from the server's state, nothing is built in.
import type { components } from "./api-schema";

type Schemas = components["schemas"];
export type Question = Schemas["QuestionOut"];
export type Training = Schemas["ParticipantTraining"];
export type QuestionResult = Schemas["ResultOut"];
export type TypeScore = Schemas["ScoreOut"];
/** An answer: a number (rating), a label or note, [lo, hi] in rad (range); null: blank. */
export type Answer = number | string | number[] | null;
export type Answers = Record<string, Answer>;

/** Degrees of an angle in rad, rounded: 0.5 → "29°". */
export function degrees(rad: number): string {
  return `${Math.round((rad * 180) / Math.PI)}°`;
}

/** Whether `answer` counts as given (a blank note or an untouched widget does not). */
export function given(answer: Answer | undefined): boolean {
  if (answer === null || answer === undefined) return false;
  return typeof answer !== "string" || answer.trim() !== "";
}

/** The required questions not answered yet, by id. */
export function missing(questions: Question[], answers: Answers): string[] {
  return questions.filter((q) => q.required && !given(answers[q.id])).map((q) => q.id);
}

/** The body of `POST /api/participant/answers`'s `answers`: given answers only, a range's ends
 *  ordered (the two thumbs may cross). */
export function submission(questions: Question[], answers: Answers): Answers {
  const out: Answers = {};
  for (const q of questions) {
    const value = answers[q.id];
    if (!given(value)) continue;
    out[q.id] = Array.isArray(value) ? [Math.min(value[0], value[1]), Math.max(value[0], value[1])] : (value ?? null);
  }
  return out;
}

/** An answer or truth as the screen shows it: a label, a number, "29°–74°" for a range. */
export function show(value: Answer | undefined): string {
  if (value === null || value === undefined || value === "") return "—";
  if (Array.isArray(value)) return `${degrees(value[0])}–${degrees(value[1])}`;
  return String(value);
}

/** "✓ right", "✗ wrong" or "" (not scored). */
export function verdict(result: Pick<QuestionResult, "correct">): string {
  if (result.correct === null) return "";
  return result.correct ? "✓ right" : "✗ wrong";
}

/** The score line of one question type: "choice: 7 of 10 (70 %)". */
export function scoreLine(score: TypeScore): string {
  const names: Record<string, string> = {
    choice: "choice", ordinal_grade: "grade", range: "range", direction: "direction", rating: "rating",
  };
  return `${names[score.type] ?? score.type}: ${score.correct} of ${score.n} (${Math.round(score.rate * 100)} %)`;
}

/** The point of the knee-range drawing at angle `rad`, on a circle of `radius` around (cx, cy):
 *  0 rad (the leg straight) points down, flexion swings the shank back (to the left). */
export function arcPoint(rad: number, cx: number, cy: number, radius: number): [number, number] {
  return [cx - radius * Math.sin(rad), cy + radius * Math.cos(rad)];
}

/** An SVG path of the arc from angle `a` to `b` [rad] (a ≤ b). */
export function arcPath(a: number, b: number, cx: number, cy: number, radius: number): string {
  const [x0, y0] = arcPoint(a, cx, cy, radius);
  const [x1, y1] = arcPoint(b, cx, cy, radius);
  const large = b - a > Math.PI ? 1 : 0;
  return `M ${x0.toFixed(1)} ${y0.toFixed(1)} A ${radius} ${radius} 0 ${large} 1 ${x1.toFixed(1)} ${y1.toFixed(1)}`;
}

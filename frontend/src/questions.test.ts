import { describe, expect, it } from "vitest";
import { arcPoint, degrees, missing, scoreLine, show, submission, verdict } from "./questions";
import type { Question } from "./questions";

const q = (id: string, type: Question["type"], required = true): Question => ({
  id, prompt: id, type, options: [], required, min: type === "range" ? -0.35 : null, max: type === "range" ? 2.4 : null,
});

describe("questions", () => {
  it("lists the required questions not answered, ignoring blank notes", () => {
    const questions = [q("symptom", "choice"), q("where", "range", false), q("note", "text", false)];
    expect(missing(questions, {})).toEqual(["symptom"]);
    expect(missing(questions, { symptom: "crepitus", note: " " })).toEqual([]);
  });
  it("submits given answers only, a range with its ends ordered", () => {
    const questions = [q("symptom", "choice"), q("where", "range", false), q("note", "text", false)];
    expect(submission(questions, { symptom: "normal", where: [1.3, 0.5], note: "" })).toEqual({
      symptom: "normal", where: [0.5, 1.3],
    });
  });
  it("shows answers, truths, verdicts and scores", () => {
    expect(degrees(Math.PI / 2)).toBe("90°");
    expect(show([0.5, 1.3])).toBe("29°–74°");
    expect(show(null)).toBe("—");
    expect(verdict({ correct: true })).toBe("✓ right");
    expect(verdict({ correct: null })).toBe("");
    expect(scoreLine({ type: "ordinal_grade", n: 4, correct: 3, rate: 0.75 })).toBe("grade: 3 of 4 (75 %)");
  });
  it("draws 0 rad straight down and 90° of flexion to the left", () => {
    const [x0, y0] = arcPoint(0, 100, 100, 50);
    const [x1, y1] = arcPoint(Math.PI / 2, 100, 100, 50);
    expect([Math.round(x0), Math.round(y0)]).toEqual([100, 150]);
    expect([Math.round(x1), Math.round(y1)]).toEqual([50, 100]);
  });
});

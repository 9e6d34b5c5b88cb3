import { describe, expect, it } from "vitest";
import { ApiError, describeError, webSocketUrl, withTicket } from "./api";

describe("ticket URLs", () => {
  it("puts the ticket, never a token, in the query", () => {
    expect(withTicket({ path: "/api/sessions/s1/export.csv", ticket: "t/k+1" })).toBe("/api/sessions/s1/export.csv?ticket=t%2Fk%2B1");
    expect(withTicket({ path: "/api/report/report.html?x=1", ticket: "abc" })).toBe("/api/report/report.html?x=1&ticket=abc");
  });
  it("makes a WebSocket URL on the page's host and scheme", () => {
    expect(webSocketUrl("/api/live?ticket=abc", { protocol: "http:", host: "127.0.0.1:8000" })).toBe("ws://127.0.0.1:8000/api/live?ticket=abc");
    expect(webSocketUrl("/api/live?ticket=abc", { protocol: "https:", host: "lab.example" })).toBe("wss://lab.example/api/live?ticket=abc");
  });
});

describe("error text", () => {
  it("says what was wrong and what is accepted", () => {
    const error = new ApiError(422, { error: "invalid", detail: "rating 11 is out of range", accepted: "0 to 10 in steps of 1" });
    expect(describeError(error)).toBe("rating 11 is out of range (accepted: 0 to 10 in steps of 1)");
    expect(describeError(new ApiError(404, { error: "not_found", detail: "no such session" }))).toBe("no such session");
    expect(describeError(new DOMException("x", "AbortError"))).toBe("the server did not answer in time");
  });
});

// A small typed client of the crepitus API. Tokens: the experimenter secret (from the link the
// server prints, #key=…), a participant token (from pairing) or an observer token (#token=…).

export interface ApiErrorBody {
  error: string;
  detail: string;
  accepted?: string | null;
}

export class ApiError extends Error {
  constructor(
    readonly status: number,
    readonly body: ApiErrorBody,
  ) {
    super(body.detail || body.error || `HTTP ${status}`);
  }
}

export interface DeviceStatus {
  device_kind: string;
  connected: boolean;
  running: boolean;
  torque_enabled: boolean;
  estopped: boolean;
  faults: string[];
  loop_rate_hz: number;
  lateness_p50_ms: number;
  lateness_p99_ms: number;
  lateness_max_ms: number;
  overruns: number;
  in_trial: boolean;
}

export interface Params {
  T_k: number;
  T_smax: number;
  J: number;
  k_r: number;
}

export interface Trial {
  id: string;
  overall_index: number;
  set_index: number;
  index_in_set: number;
  status: string;
  rating: number | null;
  started_at: string | null;
  ended_at: string | null;
  reason: string | null;
  params: Params | null;
  notes: string[];
}

export interface Session {
  id: string;
  experiment: string;
  participant: string;
  status: string;
  phase: "idle" | "running" | "awaiting_rating" | "paused" | "complete";
  total_trials: number;
  done_trials: number;
  set_count: number;
  current_trial: Trial | null;
  seconds_left: number | null;
  trial_seconds: number;
  tablets_paired: number;
  trials: Trial[];
}

export interface Experiment {
  name: string;
  title: string;
  trial_count: number | null;
}

export interface Pairing {
  code: string;
  url: string;
  qr_svg: string;
  expires_at: number;
}

export interface ParticipantState {
  session_id: string;
  phase: "waiting" | "trial" | "rating" | "done";
  trial_id: string | null;
  trial_number: number | null;
  total_trials: number;
  seconds_left: number | null;
  saved_rating: number | null;
}

export interface RatingAck {
  trial_id: string;
  value: number;
  saved: boolean;
  duplicate: boolean;
}

export interface Whoami {
  role: "experimenter" | "participant" | "observer";
  session_id: string | null;
  auth_required: boolean;
}

export class Api {
  constructor(public token: string | null) {}

  async request<T>(method: string, path: string, body?: unknown, timeoutMs = 8000): Promise<T> {
    const headers: Record<string, string> = { Accept: "application/json" };
    if (this.token) headers.Authorization = `Bearer ${this.token}`;
    if (body !== undefined) headers["Content-Type"] = "application/json";
    const controller = new AbortController();
    const timer = setTimeout(() => controller.abort(), timeoutMs);
    try {
      const response = await fetch(path, {
        method,
        headers,
        body: body === undefined ? undefined : JSON.stringify(body),
        signal: controller.signal,
      });
      const text = await response.text();
      const data: unknown = text ? JSON.parse(text) : null;
      if (!response.ok) {
        const err = (data ?? {}) as Partial<ApiErrorBody>;
        throw new ApiError(response.status, {
          error: err.error ?? "error",
          detail: err.detail ?? response.statusText,
          accepted: err.accepted ?? null,
        });
      }
      return data as T;
    } finally {
      clearTimeout(timer);
    }
  }

  get<T>(path: string): Promise<T> {
    return this.request<T>("GET", path);
  }

  post<T>(path: string, body: unknown = {}): Promise<T> {
    return this.request<T>("POST", path, body);
  }

  liveUrl(): string {
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    const query = this.token ? `?token=${encodeURIComponent(this.token)}` : "";
    return `${scheme}://${location.host}/api/live${query}`;
  }
}

/** Reads `name` from the URL fragment (#key=…&code=…), which is never sent to the server. */
export function fragmentParam(name: string): string | null {
  const params = new URLSearchParams(location.hash.replace(/^#/, ""));
  return params.get(name);
}

export function describeError(error: unknown): string {
  if (error instanceof ApiError) {
    return error.body.accepted ? `${error.message} (accepted: ${error.body.accepted})` : error.message;
  }
  if (error instanceof DOMException && error.name === "AbortError") return "the server did not answer in time";
  if (error instanceof Error) return error.message;
  return String(error);
}

export function el<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  attrs: Record<string, string> = {},
  ...children: (Node | string)[]
): HTMLElementTagNameMap[K] {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
  for (const child of children) node.append(child);
  return node;
}

export function byId<T extends HTMLElement = HTMLElement>(id: string): T {
  const node = document.getElementById(id);
  if (!node) throw new Error(`element #${id} missing`);
  return node as T;
}

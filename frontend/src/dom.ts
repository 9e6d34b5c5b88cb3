// Small DOM helpers shared by the three pages.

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

/** Reads `name` from the URL fragment (#key=…&code=…), which is never sent to the server. */
export function fragmentParam(name: string): string | null {
  const params = new URLSearchParams(location.hash.replace(/^#/, ""));
  return params.get(name);
}

/** Starts a download of `url` (a same-origin file with a ticket) as if a link were clicked. */
export function download(url: string): void {
  const link = el("a", { href: url, download: "" });
  link.hidden = true;
  document.body.append(link);
  link.click();
  link.remove();
}

import { resolve } from "node:path";
import { defineConfig } from "vitest/config";

// Three pages, built into dist/ and served by `crepitus serve`.
export default defineConfig({
  base: "/",
  build: {
    outDir: "dist",
    emptyOutDir: true,
    rollupOptions: {
      input: {
        console: resolve(import.meta.dirname, "index.html"),
        participant: resolve(import.meta.dirname, "participant.html"),
        observer: resolve(import.meta.dirname, "observer.html"),
      },
    },
  },
  server: { proxy: { "/api": { target: "http://127.0.0.1:8000", ws: true } } },
  test: { environment: "node", include: ["src/**/*.test.ts"] },
});

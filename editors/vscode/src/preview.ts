// The preview panel's logic without VS Code (unit-tested with node --test): what a message from
// the viewer asks the editor to do, the slot a recipe line names, and the panel's HTML.

/** A recipe line as the viewer reports it for a clicked slot. */
export interface SlotLine {
  line: number;
  text: string;
  /** The line names the slot itself (an override or a slot pin), not only its role. */
  own: boolean;
}

/** What the editor does for a message from the viewer. */
export type Action =
  | { kind: "reveal"; line: number }
  | { kind: "offer-insert"; slot: string; role: string; choices: string[] }
  | { kind: "none" };

const SLOT = /^(face|edge) (\d+)$/;
const ROLE = /^[a-z_]+$/;

function isLine(n: unknown): n is number {
  return typeof n === "number" && Number.isInteger(n) && n >= 1;
}

/**
 * The viewer posts `proxybuild.reveal` (a recipe line clicked in its panel) and `proxybuild.slot`
 * (a component clicked, with the lines that set it). A clicked slot reveals the last line naming
 * it; one no line names offers the statements that would (`face 42 = window`, a pin of one of the
 * parameters the viewer lists for it). Anything else, or malformed, does nothing.
 */
export function actionFor(msg: unknown): Action {
  if (typeof msg !== "object" || msg === null) return { kind: "none" };
  const m = msg as Record<string, unknown>;
  if (m.type === "proxybuild.reveal") {
    return isLine(m.line) ? { kind: "reveal", line: m.line } : { kind: "none" };
  }
  if (m.type === "proxybuild.slot") {
    if (typeof m.slot !== "string" || !SLOT.test(m.slot) || typeof m.role !== "string" || !ROLE.test(m.role)) {
      return { kind: "none" };
    }
    const lines = Array.isArray(m.lines) ? (m.lines as SlotLine[]).filter((l) => l && isLine(l.line)) : [];
    const own = lines.filter((l) => l.own === true);
    if (own.length > 0) return { kind: "reveal", line: own[own.length - 1].line };
    const params = Array.isArray(m.params) ? m.params.filter((p): p is string => typeof p === "string" && /^[a-z0-9_]+$/.test(p)) : [];
    const choices = [`${m.slot} = ${m.role}`, ...params.map((p) => `${m.slot} ${m.role}.${p} = `)];
    return { kind: "offer-insert", slot: m.slot, role: m.role, choices };
  }
  return { kind: "none" };
}

/** The slot a recipe line is about (`face 42 = window`, `edge 7 pipe.diameter_m = 0.1`), if one. */
export function slotAtLine(text: string): string | null {
  const m = /^\s*(face|edge)\s+(\d+)(?![\d.-])/.exec(text);
  return m ? `${m[1]} ${Number(m[2])}` : null;
}

/**
 * The recipe the preview should show when the active editor changes: the editor's document when
 * it is a recipe other than the one shown (the preview follows the active recipe, as Markdown's
 * does), else null (another kind of file, or no editor, leaves the preview where it is).
 */
export function followTarget(shown: string | undefined, doc: { languageId: string; uri: string } | undefined): string | null {
  if (!doc || doc.languageId !== "proxy" || doc.uri === shown) return null;
  return doc.uri;
}

/** The text to append so the file ends with `statement` on a line of its own. */
export function appendText(fileText: string, statement: string): string {
  return (fileText.length === 0 || fileText.endsWith("\n") ? "" : "\n") + statement + "\n";
}

/** Where the webview's relay sends a message (see [`panelHtml`]). */
export type Relay = { to: "extension"; data: unknown } | { to: "frame"; data: unknown } | { to: "src"; url: string } | null;

/**
 * The webview's relay between the viewer's frame and the extension: the frame's messages (from the
 * server's origin) go to the extension; the extension's `proxybuild.highlight` goes to the frame,
 * and its `proxybuild.show` points the frame at another recipe's page of the same server (an
 * address of another origin is ignored). Self-contained: `panelHtml` embeds its source.
 */
export function relay(data: unknown, fromFrame: boolean, eventOrigin: string, origin: string): Relay {
  if (fromFrame) return eventOrigin === origin ? { to: "extension", data } : null;
  if (typeof data !== "object" || data === null) return null;
  const m = data as { type?: unknown; url?: unknown };
  if (m.type === "proxybuild.highlight") return { to: "frame", data };
  if (m.type === "proxybuild.show" && typeof m.url === "string") {
    try {
      return new URL(m.url).origin === origin ? { to: "src", url: m.url } : null;
    } catch {
      return null;
    }
  }
  return null;
}

/** The webview's page: the preview server's page in a frame, and [`relay`] between the two. */
export function panelHtml(url: string, nonce: string, cspSource: string): string {
  const origin = new URL(url).origin;
  const csp = [
    "default-src 'none'",
    `frame-src ${origin}`,
    `script-src 'nonce-${nonce}'`,
    `style-src ${cspSource} 'unsafe-inline'`,
  ].join("; ");
  const src = JSON.stringify(url).replace(/</g, "\\u003c");
  return `<!doctype html>
<html><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="${csp}">
<style>html,body,iframe{margin:0;padding:0;border:0;width:100%;height:100%;overflow:hidden}</style>
</head><body>
<iframe id="viewer" title="proxybuild preview"></iframe>
<script nonce="${nonce}">
const vscode = acquireVsCodeApi();
const frame = document.getElementById('viewer');
frame.src = ${src};
const origin = ${JSON.stringify(origin)};
const relay = ${relay.toString()};
window.addEventListener('message', (e) => {
  const r = relay(e.data, e.source === frame.contentWindow, e.origin, origin);
  if (!r) return;
  if (r.to === 'extension') vscode.postMessage(r.data);
  else if (r.to === 'frame') frame.contentWindow.postMessage(r.data, origin);
  else frame.src = r.url;
});
</script>
</body></html>`;
}

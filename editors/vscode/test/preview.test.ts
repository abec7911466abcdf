// The preview panel's message handling, without VS Code: node --test.
import { test } from "node:test";
import * as assert from "node:assert";
import { actionFor, appendText, followTarget, panelHtml, relay, slotAtLine } from "../src/preview";

test("a recipe line clicked in the viewer is revealed", () => {
  assert.deepStrictEqual(actionFor({ type: "proxybuild.reveal", line: 7 }), { kind: "reveal", line: 7 });
});

test("a clicked slot reveals the last line that names it, not its role's pins", () => {
  const lines = [
    { line: 3, text: "window.recess_depth_m = 0.12", own: false },
    { line: 5, text: "face 42 = window", own: true },
    { line: 9, text: "face 42 window.recess_depth_m = 0.2", own: true },
  ];
  assert.deepStrictEqual(actionFor({ type: "proxybuild.slot", slot: "face 42", role: "window", lines }), { kind: "reveal", line: 9 });
});

test("a slot no line names offers the statements that would", () => {
  const a = actionFor({
    type: "proxybuild.slot",
    slot: "face 42",
    role: "window",
    params: ["recess_depth_m", "mullion_grid", "bad name"],
    lines: [{ line: 4, text: "style \"x\"", own: false }],
  });
  assert.deepStrictEqual(a, {
    kind: "offer-insert",
    slot: "face 42",
    role: "window",
    choices: ["face 42 = window", "face 42 window.recess_depth_m = ", "face 42 window.mullion_grid = "],
  });
});

test("malformed or foreign messages do nothing", () => {
  for (const m of [
    null,
    "face 1",
    { type: "proxybuild.reveal", line: 0 },
    { type: "proxybuild.reveal", line: 2.5 },
    { type: "proxybuild.reveal", line: "3" },
    { type: "proxybuild.slot", slot: "face 1; rm -rf /", role: "window", lines: [] },
    { type: "proxybuild.slot", slot: "face 1", role: "Window\n", lines: [] },
    { type: "other", line: 3 },
  ]) {
    assert.deepStrictEqual(actionFor(m), { kind: "none" }, JSON.stringify(m));
  }
});

test("the slot under the cursor", () => {
  assert.strictEqual(slotAtLine("face 42 = window"), "face 42");
  assert.strictEqual(slotAtLine("  edge 007 pipe.diameter_m = 0.1"), "edge 7");
  assert.strictEqual(slotAtLine("face 4-9 = window"), null, "a range names no one slot");
  assert.strictEqual(slotAtLine("window.recess_depth_m = 0.12"), null);
  assert.strictEqual(slotAtLine("# face 3 = window"), null);
});

test("an inserted statement gets a line of its own", () => {
  assert.strictEqual(appendText("a\n", "face 1 = window"), "face 1 = window\n");
  assert.strictEqual(appendText("a", "face 1 = window"), "\nface 1 = window\n");
});

test("the panel frames only the preview's origin and relays messages", () => {
  const html = panelHtml("http://127.0.0.1:40123/?recipe=0", "abc", "vscode-resource:");
  assert.ok(html.includes("frame-src http://127.0.0.1:40123;"));
  assert.ok(html.includes("script-src 'nonce-abc'"));
  assert.ok(html.includes('frame.src = "http://127.0.0.1:40123/?recipe=0"'));
  assert.ok(html.includes("vscode.postMessage(r.data)"));
});

test("the preview follows the active editor to another recipe, and only to a recipe", () => {
  const shown = "file:///w/a.proxy";
  assert.strictEqual(followTarget(shown, { languageId: "proxy", uri: "file:///w/b.proxy" }), "file:///w/b.proxy");
  assert.strictEqual(followTarget(shown, { languageId: "proxy", uri: shown }), null);
  assert.strictEqual(followTarget(shown, { languageId: "plaintext", uri: "file:///w/notes.txt" }), null);
  assert.strictEqual(followTarget(shown, undefined), null);
});

test("the panel's relay: the frame to the extension, highlights to the frame, other recipes of the same server only", () => {
  const origin = "http://127.0.0.1:40123";
  const msg = { type: "proxybuild.slot", slot: "face 1" };
  assert.deepStrictEqual(relay(msg, true, origin, origin), { to: "extension", data: msg });
  assert.strictEqual(relay(msg, true, "https://evil.example", origin), null);
  const hl = { type: "proxybuild.highlight", slot: "edge 3" };
  assert.deepStrictEqual(relay(hl, false, "vscode-webview://x", origin), { to: "frame", data: hl });
  assert.deepStrictEqual(relay({ type: "proxybuild.show", url: `${origin}/?recipe=1` }, false, "", origin), {
    to: "src",
    url: `${origin}/?recipe=1`,
  });
  for (const url of ["https://evil.example/?recipe=1", "javascript:alert(1)", "not a url", 7]) {
    assert.strictEqual(relay({ type: "proxybuild.show", url }, false, "", origin), null, String(url));
  }
  assert.strictEqual(relay("proxybuild.show", false, "", origin), null);
  // The page embeds this very function.
  assert.ok(panelHtml(`${origin}/?recipe=0`, "abc", "vscode-resource:").includes(`const relay = ${relay.toString()};`));
});

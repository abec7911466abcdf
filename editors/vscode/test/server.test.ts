// The server lookup, without VS Code: node --test.
import { test } from "node:test";
import * as assert from "node:assert";
import { findServer, serverSettings } from "../src/server";

const base = { setting: "", extensionPath: "/ext", platform: "linux" as NodeJS.Platform, envPath: "/usr/local/bin:/usr/bin" };

test("the setting wins when it names an executable", () => {
  const r = findServer({ ...base, setting: "/opt/pb/proxybuild", isExecutable: () => true });
  assert.deepStrictEqual(r, { command: "/opt/pb/proxybuild", from: "setting" });
});

test("a setting that names nothing is an error, not a silent fallback", () => {
  const r = findServer({ ...base, setting: "/nope/proxybuild", isExecutable: (f) => f === "/ext/server/proxybuild" });
  assert.ok("error" in r && r.error.includes("/nope/proxybuild"));
});

test("then the bundled binary, then PATH", () => {
  assert.deepStrictEqual(findServer({ ...base, isExecutable: (f) => f === "/ext/server/proxybuild" || f === "/usr/bin/proxybuild" }), { command: "/ext/server/proxybuild", from: "bundled" });
  assert.deepStrictEqual(findServer({ ...base, isExecutable: (f) => f === "/usr/bin/proxybuild" }), { command: "/usr/bin/proxybuild", from: "path" });
});

test("windows names the .exe and splits PATH on ;", () => {
  const r = findServer({ ...base, platform: "win32", envPath: "C:\\a;C:\\b", isExecutable: (f) => f.endsWith("proxybuild.exe") && f.startsWith("C:\\b") });
  assert.ok("command" in r && r.from === "path");
});

test("nothing found says how to fix it", () => {
  const r = findServer({ ...base, isExecutable: () => false });
  assert.ok("error" in r && r.error.includes("proxybuild.server.path"));
});

test("settings are passed to the server under the names it reads", () => {
  const vals: Record<string, unknown> = { allowShellsOutsideWorkspace: true, buildOnChange: false, assets: "", styles: "my/styles", maxShellBytes: 1000, llmHost: "http://gpu:11434" };
  assert.deepStrictEqual(serverSettings((k) => vals[k]), { allowShellsOutsideWorkspace: true, buildOnChange: false, assets: undefined, styles: "my/styles", maxShellBytes: 1000, llmHost: "http://gpu:11434" });
});

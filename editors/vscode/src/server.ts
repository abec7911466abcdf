// Where the proxybuild binary is: the `proxybuild.server.path` setting, else the binary bundled
// in the extension (`server/proxybuild`), else `proxybuild` on PATH. No `vscode` import, so it
// is tested with plain Node (test/server.test.ts).
import * as path from "path";

export interface Lookup {
  /** The `proxybuild.server.path` setting ("" when unset). */
  setting: string;
  /** The extension's folder. */
  extensionPath: string;
  platform: NodeJS.Platform;
  /** The PATH environment variable. */
  envPath: string;
  /** Whether a file exists and can be run. */
  isExecutable: (file: string) => boolean;
}

export type Found = { command: string; from: "setting" | "bundled" | "path" } | { error: string };

export function findServer(l: Lookup): Found {
  const exe = l.platform === "win32" ? "proxybuild.exe" : "proxybuild";
  if (l.setting.trim() !== "") {
    const p = l.setting.trim();
    return l.isExecutable(p) ? { command: p, from: "setting" } : { error: `proxybuild.server.path is set to ${p}, which is not an executable file` };
  }
  const bundled = path.join(l.extensionPath, "server", exe);
  if (l.isExecutable(bundled)) {
    return { command: bundled, from: "bundled" };
  }
  const sep = l.platform === "win32" ? ";" : ":";
  for (const dir of l.envPath.split(sep)) {
    if (dir === "") continue;
    const candidate = path.join(dir, exe);
    if (l.isExecutable(candidate)) {
      return { command: candidate, from: "path" };
    }
  }
  return { error: "proxybuild was not found: set proxybuild.server.path, or put proxybuild on PATH (cargo install --path .)" };
}

/** The settings the server reads, from the `proxybuild` configuration section. */
export function serverSettings(get: (key: string) => unknown): Record<string, unknown> {
  const str = (k: string) => {
    const v = get(k);
    return typeof v === "string" && v !== "" ? v : undefined;
  };
  return {
    allowShellsOutsideWorkspace: get("allowShellsOutsideWorkspace") === true,
    buildOnChange: get("buildOnChange") === true,
    assets: str("assets"),
    styles: str("styles"),
    maxShellBytes: typeof get("maxShellBytes") === "number" ? get("maxShellBytes") : undefined,
    llmHost: str("llmHost"),
  };
}

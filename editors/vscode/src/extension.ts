// The VS Code side of proxybuild: starts `proxybuild lsp` for `.proxy` files and passes the
// `proxybuild.*` settings to it.
import * as fs from "fs";
import * as vscode from "vscode";
import { LanguageClient, LanguageClientOptions, ServerOptions, TransportKind } from "vscode-languageclient/node";
import { findServer, serverSettings } from "./server";

let client: LanguageClient | undefined;

function isExecutable(file: string): boolean {
  try {
    fs.accessSync(file, fs.constants.X_OK);
    return fs.statSync(file).isFile();
  } catch {
    return false;
  }
}

export async function activate(context: vscode.ExtensionContext): Promise<void> {
  const config = vscode.workspace.getConfiguration("proxybuild");
  const found = findServer({
    setting: config.get<string>("server.path") ?? "",
    extensionPath: context.extensionPath,
    platform: process.platform,
    envPath: process.env.PATH ?? "",
    isExecutable,
  });
  if ("error" in found) {
    void vscode.window.showErrorMessage(found.error);
    return;
  }
  const run = { command: found.command, args: ["lsp"], transport: TransportKind.stdio };
  const serverOptions: ServerOptions = { run, debug: run };
  const clientOptions: LanguageClientOptions = {
    documentSelector: [{ scheme: "file", language: "proxy" }],
    initializationOptions: serverSettings((k) => config.get(k)),
    synchronize: { configurationSection: "proxybuild" },
  };
  client = new LanguageClient("proxybuild", "proxybuild", serverOptions, clientOptions);
  await client.start();
  context.subscriptions.push({ dispose: () => void client?.stop() });
}

export async function deactivate(): Promise<void> {
  await client?.stop();
}

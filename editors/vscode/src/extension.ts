// The VS Code side of proxybuild: starts `proxybuild lsp` for `.proxy` files and passes the
// `proxybuild.*` settings to it.
import * as fs from "fs";
import * as vscode from "vscode";
import { LanguageClient, LanguageClientOptions, ServerOptions, TransportKind } from "vscode-languageclient/node";
import { findServer, serverSettings } from "./server";
import { actionFor, appendText, followTarget, panelHtml, slotAtLine } from "./preview";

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
  context.subscriptions.push(vscode.commands.registerCommand("proxybuild.openPreview", () => openPreview(context)));
  // The cursor on a `face N` / `edge N` line highlights that slot in the preview.
  context.subscriptions.push(
    vscode.window.onDidChangeTextEditorSelection((e) => {
      if (!preview || e.textEditor.document.uri.toString() !== preview.uri) return;
      const slot = slotAtLine(e.textEditor.document.lineAt(e.selections[0].active.line).text);
      void preview.panel.webview.postMessage({ type: "proxybuild.highlight", slot });
    }),
  );
  // The preview follows the active recipe.
  context.subscriptions.push(
    vscode.window.onDidChangeActiveTextEditor((ed) => {
      if (!preview || !ed) return;
      if (followTarget(preview.uri, { languageId: ed.document.languageId, uri: ed.document.uri.toString() })) {
        void show(context, ed.document);
      }
    }),
  );
}

/** The preview panel and the recipe it shows (one panel, following the active recipe). */
let preview: { panel: vscode.WebviewPanel; uri: string } | undefined;

function nonce(): string {
  let s = "";
  for (let i = 0; i < 32; i++) s += "abcdefghijklmnopqrstuvwxyz0123456789"[Math.floor(Math.random() * 36)];
  return s;
}

/** "proxybuild: Open Preview to the Side": the language server's live preview of the recipe. */
async function openPreview(context: vscode.ExtensionContext): Promise<void> {
  const editor = vscode.window.activeTextEditor;
  if (!editor || editor.document.languageId !== "proxy" || !client) {
    void vscode.window.showWarningMessage("proxybuild: open a .proxy recipe first");
    return;
  }
  await show(context, editor.document);
  preview?.panel.reveal(vscode.ViewColumn.Beside, true);
}

/** Show recipe `doc` in the preview panel, making the panel if there is none. */
async function show(context: vscode.ExtensionContext, doc: vscode.TextDocument): Promise<void> {
  if (!client) return;
  const key = doc.uri.toString();
  const answer = (await client.sendRequest("workspace/executeCommand", {
    command: "proxybuild.preview",
    arguments: [key],
  })) as { url?: string; error?: string } | null;
  if (!answer || !answer.url) {
    void vscode.window.showErrorMessage(`proxybuild: no preview: ${answer?.error ?? "the server did not answer"}`);
    return;
  }
  const external = (await vscode.env.asExternalUri(vscode.Uri.parse(answer.url))).toString(true);
  const title = `Preview ${doc.uri.path.split("/").pop()}`;
  if (preview) {
    preview.uri = key;
    preview.panel.title = title;
    void preview.panel.webview.postMessage({ type: "proxybuild.show", url: external });
    return;
  }
  const panel = vscode.window.createWebviewPanel(
    "proxybuild.preview",
    title,
    { viewColumn: vscode.ViewColumn.Beside, preserveFocus: true },
    { enableScripts: true, retainContextWhenHidden: true },
  );
  panel.webview.html = panelHtml(external, nonce(), panel.webview.cspSource);
  preview = { panel, uri: key };
  panel.onDidDispose(() => (preview = undefined), null, context.subscriptions);
  panel.webview.onDidReceiveMessage((msg) => void answerViewer(msg), null, context.subscriptions);
}

/** What the viewer asked, for the recipe the panel shows now. */
async function answerViewer(msg: unknown): Promise<void> {
  const doc = preview && vscode.workspace.textDocuments.find((d) => d.uri.toString() === preview?.uri);
  if (!doc) return;
  const column = vscode.window.visibleTextEditors.find((e) => e.document === doc)?.viewColumn ?? vscode.ViewColumn.One;
  const action = actionFor(msg);
  if (action.kind === "reveal") {
    const ed = await vscode.window.showTextDocument(doc, { viewColumn: column, preserveFocus: false });
    const pos = new vscode.Position(action.line - 1, 0);
    ed.selection = new vscode.Selection(pos, pos);
    ed.revealRange(new vscode.Range(pos, pos), vscode.TextEditorRevealType.InCenterIfOutsideViewport);
  } else if (action.kind === "offer-insert") {
    const pick = await vscode.window.showQuickPick(action.choices, {
      placeHolder: `${action.slot} (${action.role}): no line sets it; insert at the end of the recipe`,
    });
    if (!pick) return;
    const edit = new vscode.WorkspaceEdit();
    const end = doc.lineAt(doc.lineCount - 1).range.end;
    edit.insert(doc.uri, end, appendText(doc.getText(), pick));
    await vscode.workspace.applyEdit(edit);
    const ed = await vscode.window.showTextDocument(doc, { viewColumn: column });
    const last = new vscode.Position(Math.max(doc.lineCount - 2, 0), pick.length);
    ed.selection = new vscode.Selection(last, last);
  }
}

export async function deactivate(): Promise<void> {
  await client?.stop();
}

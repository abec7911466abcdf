//! `proxybuild lsp`: the language server (tower-lsp-server over stdio). The only module that
//! knows the protocol's types.
//!
//! The protocol's handlers never compute: they record each document change and send a job to one
//! worker thread, which owns the [`Engine`] and the documents' latest outcomes. The worker takes
//! every job waiting, keeps only the newest text of each document, computes, and publishes the
//! diagnostics through one task that sends them in order; a result whose document has changed
//! since (its generation moved on) is dropped, so only the newest version is ever published.
//! Queries (hover, completion, …) are answered by the worker from the newest outcome. A watcher
//! on the documents' shells (and the user's asset and style folders) sends the worker the paths
//! that changed. Nothing but the protocol is written to stdout.

pub mod bench;

use std::collections::{BTreeMap, HashMap};
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;
use tower_lsp_server::jsonrpc::Result as RpcResult;
use tower_lsp_server::ls_types::*;
use tower_lsp_server::{Client, ClientSocket, LanguageServer, LspService, Server};

use crate::daemon::ide::{self, ItemKind, SymbolKind as Sk};
use crate::daemon::watch::Sources;
use crate::daemon::{FileWatcher, dependencies};
use crate::engine::{Diag, Engine, Outcome, Settings};
use crate::recipe::Span;
use crate::recipe::check::Severity;

/// What the server is started with (the command line); the client's settings add to it.
#[derive(Debug, Clone, Default)]
pub struct Options {
    pub sources: Sources,
    pub build: crate::instantiate::Options,
}

/// The client's settings (`initializationOptions`, or `proxybuild` in
/// `workspace/didChangeConfiguration`).
#[derive(Debug, Clone, Default, serde::Deserialize)]
#[serde(rename_all = "camelCase", default)]
pub struct ClientSettings {
    /// Read shells from outside the workspace.
    pub allow_shells_outside_workspace: bool,
    /// Also write the GLB after each change (not only on save).
    pub build_on_change: bool,
    /// Extra asset and style folders.
    pub assets: Option<PathBuf>,
    pub styles: Option<PathBuf>,
    pub max_shell_bytes: Option<u64>,
    /// The Ollama host for the LLM attribute source (a project's proxybuild.toml may name only
    /// loopback; this may name another machine).
    pub llm_host: Option<String>,
}

type Reply<T> = oneshot::Sender<T>;

enum Query {
    Hover(Position, Reply<Option<Hover>>),
    Complete(Position, Reply<Vec<CompletionItem>>),
    Actions(Range, Reply<Vec<CodeActionOrCommand>>),
    Symbols(Reply<Vec<DocumentSymbol>>),
    Format(Reply<Option<Vec<TextEdit>>>),
    Definition(Position, Reply<Option<Location>>),
    /// Serve the document's live preview (`proxybuild.preview`): `{"url"}` or `{"error"}`.
    Preview(Reply<serde_json::Value>),
}

enum Job {
    Init {
        root: Option<PathBuf>,
        settings: ClientSettings,
    },
    Settings(ClientSettings),
    /// A document's newest text (`generation` counts its changes).
    Text {
        uri: Uri,
        version: Option<i32>,
        text: String,
        generation: u64,
    },
    Save {
        uri: Uri,
        text: Option<String>,
        generation: u64,
    },
    Close {
        uri: Uri,
    },
    Files(Vec<PathBuf>),
    Query(Uri, Query),
}

type Publish = (Uri, Vec<Diagnostic>, Option<i32>);

/// What the worker sends the client, in order.
enum Out {
    Diagnostics(Publish),
    Built(BuiltParams),
}

/// `proxybuild/built`: a computed document's model is assembled (and written, on a save) — sent
/// after its `publishDiagnostics`, which do not wait for the GLB.
enum Built {}

#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct BuiltParams {
    uri: Uri,
    version: Option<i32>,
    /// The recipe built (no error): the model is in the preview, and written if `written`.
    built: bool,
    /// The file written, on a save that wrote one.
    written: Option<String>,
}

impl notification::Notification for Built {
    type Params = BuiltParams;
    const METHOD: &'static str = "proxybuild/built";
}

/// The command that serves a recipe's live preview.
const PREVIEW_COMMAND: &str = "proxybuild.preview";

pub struct Backend {
    client: Client,
    jobs: mpsc::Sender<Job>,
    gens: Arc<Mutex<BTreeMap<Uri, u64>>>,
    publish_rx: Mutex<Option<tokio::sync::mpsc::UnboundedReceiver<Out>>>,
}

/// The service (for tests: drive it in-process through the returned socket).
pub fn service(opts: Options) -> (LspService<Backend>, ClientSocket) {
    LspService::new(move |client| Backend::new(client, opts))
}

/// Serves on stdin/stdout until the client exits.
pub fn serve_stdio(opts: Options) -> std::io::Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async move {
        let (service, socket) = service(opts);
        Server::new(tokio::io::stdin(), tokio::io::stdout(), socket).serve(service).await;
    });
    // The worker thread ends with its channel; do not wait on it.
    rt.shutdown_timeout(Duration::from_millis(200));
    Ok(())
}

impl Backend {
    fn new(client: Client, opts: Options) -> Backend {
        let (tx, rx) = mpsc::channel::<Job>();
        let (ptx, prx) = tokio::sync::mpsc::unbounded_channel();
        let gens = Arc::new(Mutex::new(BTreeMap::new()));
        let (g, files_tx) = (gens.clone(), tx.clone());
        std::thread::Builder::new()
            .name("proxybuild-worker".into())
            .spawn(move || Worker::run(rx, files_tx, ptx, g, opts))
            .expect("spawning the worker thread");
        Backend { client, jobs: tx, gens, publish_rx: Mutex::new(Some(prx)) }
    }

    fn send(&self, job: Job) {
        if self.jobs.send(job).is_err() {
            tracing::error!("the worker has stopped");
        }
    }

    fn bump(&self, uri: &Uri) -> u64 {
        let mut g = self.gens.lock().unwrap_or_else(|e| e.into_inner());
        let n = g.entry(uri.clone()).or_insert(0);
        *n += 1;
        *n
    }

    async fn ask<T: Default>(&self, uri: Uri, make: impl FnOnce(Reply<T>) -> Query) -> T {
        let (tx, rx) = oneshot::channel();
        self.send(Job::Query(uri, make(tx)));
        match tokio::time::timeout(Duration::from_secs(20), rx).await {
            Ok(Ok(v)) => v,
            _ => T::default(),
        }
    }
}

fn settings_from(v: Option<serde_json::Value>) -> ClientSettings {
    let v = v.unwrap_or_default();
    let v = v.get("proxybuild").cloned().unwrap_or(v);
    serde_json::from_value(v).unwrap_or_default()
}

impl LanguageServer for Backend {
    async fn initialize(&self, p: InitializeParams) -> RpcResult<InitializeResult> {
        let root = p
            .workspace_folders
            .as_ref()
            .and_then(|f| f.first())
            .and_then(|f| f.uri.to_file_path().map(|p| p.into_owned()));
        #[allow(deprecated)]
        let root = root.or_else(|| p.root_uri.as_ref().and_then(|u| u.to_file_path().map(|p| p.into_owned())));
        self.send(Job::Init { root, settings: settings_from(p.initialization_options) });
        Ok(InitializeResult {
            server_info: Some(ServerInfo {
                name: "proxybuild".into(),
                version: Some(env!("CARGO_PKG_VERSION").into()),
            }),
            capabilities: ServerCapabilities {
                text_document_sync: Some(TextDocumentSyncCapability::Options(TextDocumentSyncOptions {
                    open_close: Some(true),
                    change: Some(TextDocumentSyncKind::FULL),
                    save: Some(TextDocumentSyncSaveOptions::SaveOptions(SaveOptions { include_text: Some(true) })),
                    ..Default::default()
                })),
                hover_provider: Some(HoverProviderCapability::Simple(true)),
                completion_provider: Some(CompletionOptions {
                    trigger_characters: Some(vec![".".into(), " ".into(), "\"".into()]),
                    ..Default::default()
                }),
                code_action_provider: Some(CodeActionProviderCapability::Options(CodeActionOptions {
                    code_action_kinds: Some(vec![CodeActionKind::QUICKFIX]),
                    ..Default::default()
                })),
                document_symbol_provider: Some(OneOf::Left(true)),
                document_formatting_provider: Some(OneOf::Left(true)),
                execute_command_provider: Some(ExecuteCommandOptions {
                    commands: vec![PREVIEW_COMMAND.into()],
                    ..Default::default()
                }),
                definition_provider: Some(OneOf::Left(true)),
                ..Default::default()
            },
            ..Default::default()
        })
    }

    async fn initialized(&self, _: InitializedParams) {
        // Publishing starts now: notifications sent before `initialized` would be dropped.
        let rx = self.publish_rx.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(mut rx) = rx {
            let client = self.client.clone();
            tokio::spawn(async move {
                while let Some(out) = rx.recv().await {
                    match out {
                        Out::Diagnostics((uri, diags, version)) => {
                            client.publish_diagnostics(uri, diags, version).await
                        }
                        Out::Built(b) => client.send_notification::<Built>(b).await,
                    }
                }
            });
        }
    }

    async fn shutdown(&self) -> RpcResult<()> {
        Ok(())
    }

    async fn did_open(&self, p: DidOpenTextDocumentParams) {
        let generation = self.bump(&p.text_document.uri);
        self.send(Job::Text {
            uri: p.text_document.uri,
            version: Some(p.text_document.version),
            text: p.text_document.text,
            generation,
        });
    }

    async fn did_change(&self, p: DidChangeTextDocumentParams) {
        // Full sync: the last change holds the whole text.
        let Some(c) = p.content_changes.into_iter().last() else { return };
        let generation = self.bump(&p.text_document.uri);
        self.send(Job::Text {
            uri: p.text_document.uri,
            version: Some(p.text_document.version),
            text: c.text,
            generation,
        });
    }

    async fn did_save(&self, p: DidSaveTextDocumentParams) {
        let generation = if p.text.is_some() {
            self.bump(&p.text_document.uri)
        } else {
            self.gens.lock().map(|g| g.get(&p.text_document.uri).copied().unwrap_or(0)).unwrap_or(0)
        };
        self.send(Job::Save { uri: p.text_document.uri, text: p.text, generation });
    }

    async fn did_close(&self, p: DidCloseTextDocumentParams) {
        self.bump(&p.text_document.uri);
        self.send(Job::Close { uri: p.text_document.uri });
    }

    async fn did_change_configuration(&self, p: DidChangeConfigurationParams) {
        self.send(Job::Settings(settings_from(Some(p.settings))));
    }

    async fn hover(&self, p: HoverParams) -> RpcResult<Option<Hover>> {
        let pos = p.text_document_position_params.position;
        Ok(self.ask(p.text_document_position_params.text_document.uri, |r| Query::Hover(pos, r)).await)
    }

    async fn completion(&self, p: CompletionParams) -> RpcResult<Option<CompletionResponse>> {
        let pos = p.text_document_position.position;
        let items = self.ask(p.text_document_position.text_document.uri, |r| Query::Complete(pos, r)).await;
        Ok(Some(CompletionResponse::Array(items)))
    }

    async fn code_action(&self, p: CodeActionParams) -> RpcResult<Option<CodeActionResponse>> {
        let range = p.range;
        Ok(Some(self.ask(p.text_document.uri, |r| Query::Actions(range, r)).await))
    }

    async fn document_symbol(&self, p: DocumentSymbolParams) -> RpcResult<Option<DocumentSymbolResponse>> {
        Ok(Some(DocumentSymbolResponse::Nested(self.ask(p.text_document.uri, Query::Symbols).await)))
    }

    async fn formatting(&self, p: DocumentFormattingParams) -> RpcResult<Option<Vec<TextEdit>>> {
        Ok(self.ask(p.text_document.uri, Query::Format).await)
    }

    /// `proxybuild.preview [URI]`: serve the recipe's live preview (`daemon::preview`), answering
    /// `{"url": "http://127.0.0.1:PORT/?recipe=N"}`; later computations of it are published there.
    async fn execute_command(&self, p: ExecuteCommandParams) -> RpcResult<Option<LSPAny>> {
        if p.command != PREVIEW_COMMAND {
            return Err(tower_lsp_server::jsonrpc::Error::method_not_found());
        }
        let uri = p.arguments.first().and_then(|a| a.as_str()).and_then(|s| s.parse::<Uri>().ok());
        let Some(uri) = uri else {
            return Err(tower_lsp_server::jsonrpc::Error::invalid_params("proxybuild.preview takes the recipe's URI"));
        };
        Ok(Some(self.ask(uri, Query::Preview).await))
    }

    async fn goto_definition(&self, p: GotoDefinitionParams) -> RpcResult<Option<GotoDefinitionResponse>> {
        let pos = p.text_document_position_params.position;
        Ok(self
            .ask(p.text_document_position_params.text_document.uri, |r| Query::Definition(pos, r))
            .await
            .map(GotoDefinitionResponse::Scalar))
    }
}

/// A document the worker knows.
struct Doc {
    path: PathBuf,
    version: Option<i32>,
    text: String,
    generation: u64,
    /// Changed since the last save (a rebuild caused by a shell change writes only a saved one).
    dirty: bool,
    outcome: Option<Outcome>,
}

struct Worker {
    engine: Option<Engine>,
    opts: Options,
    client_settings: ClientSettings,
    root: Option<PathBuf>,
    docs: BTreeMap<Uri, Doc>,
    publish: tokio::sync::mpsc::UnboundedSender<Out>,
    gens: Arc<Mutex<BTreeMap<Uri, u64>>>,
    watcher: Option<FileWatcher>,
    /// The live preview, once an editor asked for one: its hub and address, and each previewed
    /// document's recipe index there.
    preview: Option<(Arc<crate::daemon::preview::Hub>, std::net::SocketAddr)>,
    previewed: BTreeMap<Uri, usize>,
    /// Outcomes replaced by this round's computations, dropped once its results are sent.
    retired: Vec<Outcome>,
}

impl Worker {
    fn run(
        rx: mpsc::Receiver<Job>,
        files_tx: mpsc::Sender<Job>,
        publish: tokio::sync::mpsc::UnboundedSender<Out>,
        gens: Arc<Mutex<BTreeMap<Uri, u64>>>,
        opts: Options,
    ) {
        let watcher = FileWatcher::new(move |paths| {
            let _ = files_tx.send(Job::Files(paths));
        })
        .map_err(|e| tracing::warn!("file watching is off: {e}"))
        .ok();
        let mut w = Worker {
            engine: None,
            opts,
            client_settings: ClientSettings::default(),
            root: None,
            docs: BTreeMap::new(),
            publish,
            retired: Vec::new(),
            gens,
            watcher,
            preview: None,
            previewed: BTreeMap::new(),
        };
        while let Ok(first) = rx.recv() {
            let mut batch = vec![first];
            batch.extend(rx.try_iter());
            w.batch(batch);
        }
    }

    fn settings(&self) -> Settings {
        Settings {
            workspace: self.root.clone(),
            allow_outside_shells: self.client_settings.allow_shells_outside_workspace,
            max_shell_bytes: self.client_settings.max_shell_bytes.unwrap_or(Settings::default().max_shell_bytes),
            build: self.opts.build,
            llm_host: self.client_settings.llm_host.clone(),
            ..Settings::default()
        }
    }

    /// The asset and style folders: the client's settings (relative to the workspace root), else
    /// the command line's.
    fn sources(&self) -> Sources {
        let rel = |p: &PathBuf| match &self.root {
            Some(r) if p.is_relative() => r.join(p),
            _ => p.clone(),
        };
        Sources {
            assets: self.client_settings.assets.as_ref().map(rel).or(self.opts.sources.assets.clone()),
            styles: self.client_settings.styles.as_ref().map(rel).or(self.opts.sources.styles.clone()),
        }
    }

    /// The engine, made on first use (and again after the settings changed).
    fn engine(&mut self) -> Option<&mut Engine> {
        if self.engine.is_none() {
            match Engine::shipped(self.settings()) {
                Ok(mut e) => {
                    let sources = self.sources();
                    let dirs: Vec<PathBuf> = sources.dirs().into_iter().collect();
                    for err in sources.reload(&mut e, &dirs) {
                        tracing::error!("{err}");
                    }
                    self.engine = Some(e);
                }
                Err(err) => tracing::error!("cannot start the engine: {err}"),
            }
        }
        self.engine.as_mut()
    }

    fn batch(&mut self, jobs: Vec<Job>) {
        // Documents to compute, and whether to write their GLB.
        let mut todo: BTreeMap<Uri, bool> = BTreeMap::new();
        let mut queries = Vec::new();
        for job in jobs {
            match job {
                Job::Init { root, settings } => {
                    self.root = root;
                    self.client_settings = settings;
                    self.engine = None;
                }
                Job::Settings(s) => {
                    self.client_settings = s;
                    self.engine = None;
                    todo.extend(self.docs.keys().map(|u| (u.clone(), false)));
                }
                Job::Text { uri, version, text, generation } => {
                    let path = uri
                        .to_file_path()
                        .map(|p| p.into_owned())
                        .unwrap_or_else(|| PathBuf::from(uri.path().as_str()));
                    let doc = self.docs.entry(uri.clone()).or_insert_with(|| Doc {
                        path,
                        version,
                        text: String::new(),
                        generation,
                        dirty: false,
                        outcome: None,
                    });
                    doc.dirty = doc.outcome.is_some() && doc.text != text;
                    doc.version = version;
                    doc.text = text;
                    doc.generation = generation;
                    let write = self.client_settings.build_on_change;
                    let e = todo.entry(uri).or_insert(false);
                    *e |= write;
                }
                Job::Save { uri, text, generation } => {
                    if let Some(doc) = self.docs.get_mut(&uri) {
                        if let Some(t) = text {
                            doc.text = t;
                            doc.generation = generation;
                        }
                        doc.dirty = false;
                        todo.insert(uri, true);
                    }
                }
                Job::Close { uri } => {
                    if let Some(doc) = self.docs.remove(&uri) {
                        if let Some(e) = self.engine.as_mut() {
                            e.forget(&doc.path);
                        }
                        let _ = self.publish.send(Out::Diagnostics((uri.clone(), Vec::new(), None)));
                    }
                    todo.remove(&uri);
                }
                Job::Files(paths) => {
                    let sources = self.sources();
                    let reload = sources.dirs().iter().any(|d| paths.iter().any(|p| p.starts_with(d)));
                    if reload && let Some(e) = self.engine.as_mut() {
                        for err in sources.reload(e, &paths) {
                            tracing::error!("{err}");
                        }
                    }
                    for (uri, doc) in &self.docs {
                        let deps = doc.outcome.as_ref().map(dependencies).unwrap_or_default();
                        if reload || deps.iter().any(|d| paths.contains(d)) {
                            let e = todo.entry(uri.clone()).or_insert(false);
                            *e |= !doc.dirty;
                        }
                    }
                }
                Job::Query(uri, q) => queries.push((uri, q)),
            }
        }
        let mut publish = Vec::new();
        for uri in todo.keys() {
            publish.extend(self.compute(uri));
        }
        // Watch the new dependencies before anyone hears of the results, so a change made right
        // after a publish is not missed.
        self.rewatch();
        for p in publish {
            let _ = self.publish.send(Out::Diagnostics(p));
        }
        // The diagnostics are out; now the models (GLB assembled, written on a save, previewed).
        for (uri, write) in todo {
            self.finish(&uri, write);
        }
        self.retired.clear();
        for (uri, q) in queries {
            match q {
                Query::Preview(r) => {
                    let _ = r.send(self.start_preview(&uri));
                }
                q => self.answer(&uri, q),
            }
        }
    }

    /// Computes a document; what to publish, unless a newer text has arrived meanwhile.
    fn compute(&mut self, uri: &Uri) -> Option<Publish> {
        let (path, text) = self.docs.get(uri).map(|d| (d.path.clone(), d.text.clone()))?;
        let engine = self.engine()?;
        let t = Instant::now();
        // The engine turns a panic of its own into an `internal-error` outcome; this guard is for
        // anything around it, reported the same way.
        let outcome = match crate::fault::catch_mut(|| engine.compute_staged(&path, &text)) {
            Ok(o) => o,
            Err(fault) => {
                engine.forget(&path);
                tracing::error!("internal error on {}: {fault}", path.display());
                Outcome::of_fault(&path, &text, fault)
            }
        };
        tracing::info!("{}: computed in {:.1} ms", path.display(), t.elapsed().as_secs_f64() * 1e3);
        let publish = self.current(uri).then(|| self.diagnostics_of(uri, &outcome)).flatten();
        // The previous outcome (a whole building) is freed after the diagnostics are out.
        self.retired.extend(self.docs.get_mut(uri)?.outcome.replace(outcome));
        publish
    }

    /// No newer text of the document has arrived since its last computation started.
    fn current(&self, uri: &Uri) -> bool {
        let current = self.gens.lock().map(|g| g.get(uri).copied().unwrap_or(0)).unwrap_or(0);
        self.docs.get(uri).is_some_and(|d| d.generation == current)
    }

    fn diagnostics_of(&self, uri: &Uri, o: &Outcome) -> Option<Publish> {
        let doc = self.docs.get(uri)?;
        Some((uri.clone(), o.diagnostics.iter().map(|d| to_lsp(d, &o.text, uri)).collect(), doc.version))
    }

    /// After the diagnostics: the computed document's GLB assembled, put in the preview, written
    /// on a save (a failed write is published as `write-failed`, the last good file kept), and
    /// `proxybuild/built` sent.
    fn finish(&mut self, uri: &Uri, write: bool) {
        let Some(mut outcome) = self.docs.get_mut(uri).and_then(|d| d.outcome.take()) else { return };
        if let Some(e) = self.engine.as_ref() {
            let assembled = std::panic::catch_unwind(AssertUnwindSafe(|| e.assemble(&mut outcome)));
            if assembled.is_err() {
                outcome.glb_pending = false;
                tracing::error!("internal error assembling the GLB of {}", outcome.path.display());
            }
        }
        // The preview first: it serves the model from memory, so it need not wait for the file.
        if let (Some((hub, _)), Some(i)) = (&self.preview, self.previewed.get(uri)) {
            hub.publish(*i, &outcome);
        }
        let mut written = None;
        if write {
            match crate::engine::write_output(&outcome) {
                Ok(p) => written = p.map(|p| p.display().to_string()),
                Err(e) => {
                    let out = outcome.output.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
                    outcome
                        .diagnostics
                        .push(first_line_error("write-failed", format!("{out}: {e} (the last good file is kept)")));
                    if self.current(uri)
                        && let Some(p) = self.diagnostics_of(uri, &outcome)
                    {
                        let _ = self.publish.send(Out::Diagnostics(p));
                    }
                }
            }
        }
        let current = self.current(uri);
        let Some(doc) = self.docs.get_mut(uri) else { return };
        if current {
            let _ = self.publish.send(Out::Built(BuiltParams {
                uri: uri.clone(),
                version: doc.version,
                built: outcome.glb.is_some(),
                written,
            }));
        }
        doc.outcome = Some(outcome);
    }

    /// Serve the live preview (started on the first request, on a free loopback port) with this
    /// document in it, published from its last computation on.
    fn start_preview(&mut self, uri: &Uri) -> serde_json::Value {
        if self.preview.is_none() {
            let hub = crate::daemon::preview::Hub::new(&[]);
            match crate::daemon::preview::serve("127.0.0.1:0", hub.clone()) {
                Ok(server) => self.preview = Some((hub, server.addr)),
                Err(e) => return serde_json::json!({ "error": format!("cannot serve the preview: {e}") }),
            }
        }
        let Some((hub, addr)) = self.preview.clone() else { return serde_json::Value::Null };
        let name = self.docs.get(uri).map(|d| d.path.display().to_string()).unwrap_or_else(|| uri.as_str().to_string());
        let i = *self.previewed.entry(uri.clone()).or_insert_with(|| hub.add(name));
        if let Some(o) = self.docs.get(uri).and_then(|d| d.outcome.as_ref()) {
            hub.publish(i, o);
        }
        serde_json::json!({ "url": format!("http://{addr}/?recipe={i}") })
    }

    fn rewatch(&mut self) {
        let files = self.docs.values().filter_map(|d| d.outcome.as_ref()).flat_map(dependencies).collect();
        let dirs = self.sources().dirs();
        if let Some(w) = self.watcher.as_mut() {
            w.set(&files, &dirs);
        }
    }

    fn answer(&mut self, uri: &Uri, q: Query) {
        if self.engine().is_none() {
            return;
        }
        let (Some(e), Some(doc)) = (self.engine.as_ref(), self.docs.get(uri)) else { return };
        let Some(o) = doc.outcome.as_ref() else { return };
        let text = &o.text;
        let _ = std::panic::catch_unwind(AssertUnwindSafe(|| match q {
            Query::Hover(pos, r) => {
                let (line, col) = from_position(text, pos);
                let _ = r.send(ide::hover(e, o, line, col).map(|(span, value)| Hover {
                    contents: HoverContents::Markup(MarkupContent { kind: MarkupKind::Markdown, value }),
                    range: Some(range(text, &span)),
                }));
            }
            Query::Complete(pos, r) => {
                let (line, col) = from_position(text, pos);
                let l = text.split('\n').nth(line - 1).unwrap_or("");
                let before: String = l.chars().take(col - 1).collect();
                let items = ide::complete(e, o, &before)
                    .into_iter()
                    .map(|i| CompletionItem {
                        kind: Some(match i.kind {
                            ItemKind::Keyword => CompletionItemKind::KEYWORD,
                            ItemKind::Role => CompletionItemKind::ENUM,
                            ItemKind::Param => CompletionItemKind::PROPERTY,
                            ItemKind::Value => CompletionItemKind::VALUE,
                            ItemKind::Asset => CompletionItemKind::MODULE,
                            ItemKind::Slot => CompletionItemKind::REFERENCE,
                        }),
                        detail: Some(i.detail),
                        insert_text: (i.insert != i.label).then_some(i.insert),
                        label: i.label,
                        ..Default::default()
                    })
                    .collect();
                let _ = r.send(items);
            }
            Query::Actions(want, r) => {
                let (from, to) = (from_position(text, want.start).0, from_position(text, want.end).0);
                let mut out = Vec::new();
                for d in o.diagnostics.iter().filter(|d| d.span.line >= from && d.span.line <= to) {
                    for f in ide::fixes(e, o, d) {
                        let edits = f
                            .edits
                            .iter()
                            .map(|x| TextEdit {
                                range: Range {
                                    start: to_position(text, x.from.0, x.from.1),
                                    end: to_position(text, x.to.0, x.to.1),
                                },
                                new_text: x.text.clone(),
                            })
                            .collect();
                        out.push(CodeActionOrCommand::CodeAction(CodeAction {
                            title: f.title,
                            kind: Some(CodeActionKind::QUICKFIX),
                            diagnostics: Some(vec![to_lsp(d, text, uri)]),
                            edit: Some(WorkspaceEdit {
                                changes: Some(HashMap::from([(uri.clone(), edits)])),
                                ..Default::default()
                            }),
                            is_preferred: Some(f.preferred),
                            ..Default::default()
                        }));
                    }
                }
                let _ = r.send(out);
            }
            Query::Symbols(r) => {
                #[allow(deprecated)]
                let syms = ide::symbols(o)
                    .into_iter()
                    .map(|s| DocumentSymbol {
                        name: s.name,
                        detail: None,
                        kind: match s.kind {
                            Sk::File => SymbolKind::FILE,
                            Sk::Object => SymbolKind::OBJECT,
                            Sk::Text => SymbolKind::STRING,
                            Sk::Number => SymbolKind::NUMBER,
                            Sk::Override => SymbolKind::ENUM_MEMBER,
                            Sk::Asset => SymbolKind::PACKAGE,
                            Sk::Pin => SymbolKind::PROPERTY,
                        },
                        tags: None,
                        deprecated: None,
                        range: range(text, &s.span),
                        selection_range: range(text, &s.span),
                        children: None,
                    })
                    .collect();
                let _ = r.send(syms);
            }
            Query::Format(r) => {
                let f = ide::format(text);
                let lines = text.split('\n').count();
                let _ = r.send((f != *text).then(|| {
                    vec![TextEdit {
                        range: Range { start: Position::new(0, 0), end: Position::new(lines as u32, 0) },
                        new_text: f,
                    }]
                }));
            }
            Query::Definition(pos, r) => {
                let (line, _) = from_position(text, pos);
                let _ = r.send(
                    ide::definition(o, line)
                        .and_then(Uri::from_file_path)
                        .map(|uri| Location { uri, range: Range::default() }),
                );
            }
            // Answered by the job loop, which may start the server.
            Query::Preview(r) => {
                let _ = r.send(serde_json::Value::Null);
            }
        }));
    }
}

/// A 1-based line and character column as a protocol position (0-based, UTF-16 units).
fn to_position(text: &str, line: usize, col: usize) -> Position {
    let l = text.split('\n').nth(line.saturating_sub(1)).unwrap_or("");
    let units: usize = l.chars().take(col.saturating_sub(1)).map(char::len_utf16).sum();
    Position::new(line.saturating_sub(1) as u32, units as u32)
}

/// A protocol position as a 1-based line and character column.
fn from_position(text: &str, p: Position) -> (usize, usize) {
    let l = text.split('\n').nth(p.line as usize).unwrap_or("");
    let (mut units, mut col) = (0usize, 1usize);
    for c in l.chars() {
        if units >= p.character as usize {
            break;
        }
        units += c.len_utf16();
        col += 1;
    }
    (p.line as usize + 1, col)
}

fn range(text: &str, s: &Span) -> Range {
    let end_col = if s.end_col > s.col { s.end_col } else { s.col + 1 };
    Range { start: to_position(text, s.line, s.col), end: to_position(text, s.line, end_col) }
}

fn to_lsp(d: &Diag, text: &str, uri: &Uri) -> Diagnostic {
    let related: Vec<DiagnosticRelatedInformation> = d
        .related
        .iter()
        .map(|(s, m)| DiagnosticRelatedInformation {
            location: Location { uri: uri.clone(), range: range(text, s) },
            message: m.clone(),
        })
        .collect();
    Diagnostic {
        range: range(text, &d.span),
        severity: Some(match d.severity {
            Severity::Error => DiagnosticSeverity::ERROR,
            Severity::Warning => DiagnosticSeverity::WARNING,
            Severity::Info => DiagnosticSeverity::INFORMATION,
        }),
        code: Some(NumberOrString::String(d.code.to_string())),
        source: Some("proxybuild".into()),
        message: d.message.clone(),
        related_information: (!related.is_empty()).then_some(related),
        ..Default::default()
    }
}

/// An error about the whole recipe, on its first line.
fn first_line_error(code: &'static str, message: String) -> Diag {
    Diag {
        code,
        severity: Severity::Error,
        span: Span { line: 1, col: 1, end_col: 1, ..Span::default() },
        message,
        slots: Vec::new(),
        related: Vec::new(),
    }
}

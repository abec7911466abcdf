//! The engine behind `build`, `watch` and `lsp`: one recipe text in, everything the tools show
//! out — the checker's and the model's diagnostics on recipe lines, the building, its GLB bytes —
//! with each stage's result kept and keyed by what it depends on:
//!
//! - shell file (path, object, size and modification time) → shell, graph and proxy: the
//!   encoder runs only when the shell changes;
//! - recipe text → syntax tree, checks, roles with overrides and attributes: recomputed (cheap);
//! - per slot, retrieval and placement: reused from the recipe's previous build unless its inputs
//!   or the components around it changed ([`instantiate::build_with`]);
//! - the building and its GLB: reassembled from the slots.
//!
//! The engine reads shell files (through the loaders) and nothing else; writing the GLB is
//! [`write_output`]. It never panics on a recipe or a shell: every problem is a diagnostic.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Instant, SystemTime};

use crate::attrs::rules::RuleBook;
use crate::attrs::{self, Attributes};
use crate::dataset::partition::{self, Partitioned};
use crate::graph::Graph;
use crate::instantiate::{self, Building};
use crate::library::Library;
use crate::params::ParamTable;
use crate::proxy::{Model, Prediction};
use crate::recipe::check::{self, Header, Severity};
use crate::recipe::{self, IdItem, Recipe, SlotKind, Span, Stmt, Which};
use crate::roles::RoleTable;
use crate::shell::{self, LoadOptions, Shell, UpAxis};

mod style_memo;
use style_memo::StyleMemo;

/// Limits and policies a recipe cannot change (a recipe in a repository is not trusted).
#[derive(Debug, Clone)]
pub struct Settings {
    /// Outputs are written, and shells read, only inside this folder. `None`: the recipe's folder.
    pub workspace: Option<PathBuf>,
    /// Read shells from outside the workspace too.
    pub allow_outside_shells: bool,
    /// The largest recipe text accepted (bytes).
    pub max_recipe_bytes: usize,
    /// The largest shell file accepted (bytes; the loaders have their own, larger, limits).
    pub max_shell_bytes: u64,
    pub build: instantiate::Options,
    /// Bake procedural textures into the GLB (`--no-textures`: flat colours, lighter files).
    pub textures: bool,
    /// The level of detail for every recipe (`--detail`), over the recipe's own `detail`.
    pub detail: Option<instantiate::Detail>,
    /// The user's own Ollama host for the LLM attribute source: it replaces the host of any
    /// `proxybuild.toml` and may be another machine. A project file alone may name only loopback.
    pub llm_host: Option<String>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            workspace: None,
            allow_outside_shells: false,
            max_recipe_bytes: 1 << 20,
            max_shell_bytes: 256 << 20,
            build: instantiate::Options::default(),
            textures: true,
            detail: None,
            llm_host: None,
        }
    }
}

/// Codes the engine adds to the checker's (`docs/diagnostics.md`).
pub const CODES: &[&str] = &[
    "shell-outside-workspace",
    "recipe-too-large",
    "shell-too-large",
    "write-failed",
    "internal-error",
    "recipe-unreadable",
    "llm-fallback",
    "llm-host-refused",
    "partitioned",
    "partition-failed",
];

/// A diagnostic on a recipe line: the checker's or the model's.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Diag {
    pub code: &'static str,
    pub severity: Severity,
    pub span: Span,
    pub message: String,
    /// The slots it is about (`face 12`), for the model's diagnostics.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub slots: Vec<String>,
    /// Other places that bear on it: the shell line, other statements on the same slot.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub related: Vec<(Span, String)>,
}

impl Diag {
    /// A checker's diagnostic, with no slots and nothing related.
    pub fn from_check(d: check::Diagnostic) -> Diag {
        Diag {
            code: d.code,
            severity: d.severity,
            span: d.span,
            message: d.message,
            slots: Vec::new(),
            related: Vec::new(),
        }
    }

    /// `file:line:col: warning[code]: message`.
    pub fn render(&self, file: &str) -> String {
        let sev = self.severity.name();
        format!("{file}:{}:{}: {sev}[{}]: {}", self.span.line, self.span.col, self.code, self.message)
    }
}

/// The loaded shell with its graph and proxy.
pub struct Loaded {
    pub path: PathBuf,
    stamp: (u64, Option<SystemTime>),
    pub shell: Shell,
    pub graph: Graph,
    pub pred: Prediction,
    /// What the facade subdivision did: `shell` is the cut shell when it cut.
    pub partition: Partitioned,
    /// The sizes the subdivision used and where they came from, for its diagnostic.
    pub partition_sizes: Option<String>,
    /// What `up auto` found, for a file that does not say which axis is up (OBJ).
    pub up: Option<shell::up::UpDetection>,
    /// How long loading, partitioning, the graph and the prediction took (ms).
    pub timings_ms: [(&'static str, f64); 4],
}

/// One recipe computed.
pub struct Outcome {
    pub path: PathBuf,
    pub text: String,
    pub recipe: Recipe,
    pub header: Header,
    /// Sorted by line and column.
    pub diagnostics: Vec<Diag>,
    pub loaded: Option<Arc<Loaded>>,
    /// Shared, so the preview keeps it without a copy.
    pub attrs: Option<Arc<Attributes>>,
    pub building: Option<Arc<Building>>,
    /// Where the GLB goes, and its bytes (when the recipe had no error).
    pub output: Option<PathBuf>,
    pub glb: Option<bytes::Bytes>,
    /// Built, but its GLB not yet assembled ([`Engine::compute_staged`]; [`Engine::assemble`]
    /// fills `glb`).
    pub glb_pending: bool,
    /// Whether the encoder ran for this computation (the shell was new or changed).
    pub encoder_ran: bool,
    /// The files its `include` statements read.
    pub included: Vec<PathBuf>,
    /// What its GLB costs (with `glb`).
    pub budget: Option<instantiate::glb::Budget>,
    pub timings_ms: BTreeMap<String, f64>,
    /// The internal error it ended in (a panic in proxybuild, or a cancellation), also reported
    /// as an `internal-error` diagnostic on the first line.
    pub fault: Option<crate::fault::Fault>,
}

impl Outcome {
    /// Nothing computed yet.
    pub fn empty(path: &Path, text: &str) -> Outcome {
        Outcome {
            path: path.to_path_buf(),
            text: text.to_string(),
            recipe: Recipe::default(),
            header: Header::default(),
            diagnostics: Vec::new(),
            loaded: None,
            attrs: None,
            building: None,
            output: None,
            glb: None,
            glb_pending: false,
            encoder_ran: false,
            included: Vec::new(),
            budget: None,
            timings_ms: BTreeMap::new(),
            fault: None,
        }
    }

    /// A computation that ended in an internal error: nothing built, one `internal-error`
    /// diagnostic on the first line.
    pub fn of_fault(path: &Path, text: &str, fault: crate::fault::Fault) -> Outcome {
        let mut o = Outcome::empty(path, text);
        let end_col = text.lines().next().map_or(1, |l| l.chars().count() + 1);
        o.diagnostics.push(Diag {
            code: "internal-error",
            severity: Severity::Error,
            span: Span { line: 1, col: 1, end_col, start: 0, end: text.lines().next().map_or(0, str::len) },
            message: format!("{fault}; {}", crate::fault::REPORT_IT),
            slots: Vec::new(),
            related: Vec::new(),
        });
        o.fault = Some(fault);
        o
    }

    pub fn errors(&self) -> usize {
        self.diagnostics.iter().filter(|d| d.severity == Severity::Error).count()
    }
}

/// What the engine keeps between computations.
pub struct Engine {
    pub roles: RoleTable,
    pub params: ParamTable,
    pub lib: Library,
    book: RuleBook,
    /// The style texts read lately (the book's reading of a text, kept: see [`style_memo`]).
    styles: StyleMemo,
    model: Model,
    pub settings: Settings,
    shells: BTreeMap<ShellKey, Arc<Loaded>>,
    /// The last building of each recipe, for incremental rebuilds (with the shell it was built on).
    last: BTreeMap<PathBuf, (Arc<Loaded>, Arc<Building>)>,
    /// LLM answers and failures of this session, by (host, model, system, prompt); failures are
    /// retried after a minute (a recipe edited key by key must not wait on a dead host each time).
    llm_memo: Arc<LlmMemo>,
    /// The last dense embedding table (with its host), reused while it holds the texts asked for.
    dense_memo: Option<(String, Arc<crate::library::text::Dense>)>,
    /// Shells handed over by the caller (`batch`, which reads a city once), by file and object:
    /// the next recipe naming that pair takes its shell from here instead of reading the file.
    provided: BTreeMap<(PathBuf, String), Shell>,
}

/// Milliseconds since `t`.
pub fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl Engine {
    pub fn new(
        roles: RoleTable,
        params: ParamTable,
        lib: Library,
        book: RuleBook,
        model: Model,
        settings: Settings,
    ) -> Engine {
        Engine {
            roles,
            params,
            lib,
            book,
            styles: StyleMemo::default(),
            model,
            settings,
            shells: BTreeMap::new(),
            last: BTreeMap::new(),
            llm_memo: Arc::new(Mutex::new(BTreeMap::new())),
            dense_memo: None,
            provided: BTreeMap::new(),
        }
    }

    /// The shipped tables, library, style rules and model.
    pub fn shipped(settings: Settings) -> Result<Engine, String> {
        let roles = RoleTable::shipped();
        let params = ParamTable::shipped();
        let lib = Library::shipped(&roles, &params).map_err(|e| e.to_string())?;
        let book = RuleBook::shipped(&params).map_err(|e| e.to_string())?;
        let model = Model::shipped(&roles, crate::proxy::Backend::Flex).map_err(|e| e.to_string())?;
        Ok(Engine::new(roles, params, lib, book, model, settings))
    }

    /// Replaces the library or the style rules (their files changed): every kept build is dropped.
    pub fn set_library(&mut self, lib: Library) {
        self.lib = lib;
        self.dense_memo = None;
        self.last.clear();
    }
    pub fn set_book(&mut self, book: RuleBook) {
        self.book = book;
        self.styles.clear();
        self.last.clear();
    }

    /// Forgets what was kept for a recipe (its document closed).
    pub fn forget(&mut self, recipe: &Path) {
        self.last.remove(recipe);
    }

    /// Hands over the shell of `object` in `file`, read by the caller: the next recipe whose
    /// `shell` and `object` name them builds on it without reading the file (once; `batch` reads
    /// a city once and builds each building from it). The recipe's `up`, `scale`, `height` and
    /// `partition` still apply.
    pub fn provide_shell(&mut self, file: &Path, object: &str, shell: Shell) {
        self.provided.insert((file.to_path_buf(), object.to_string()), shell);
    }

    /// The workspace a recipe's outputs and shells must stay in.
    /// The workspace of a recipe: the configured one when the recipe lies inside it, else the
    /// recipe's own folder.
    pub fn workspace_of(&self, recipe: &Path) -> PathBuf {
        match &self.settings.workspace {
            Some(w) if check::inside(&crate::io::normalize(w), &crate::io::normalize(recipe)) => w.clone(),
            _ => dir_of(recipe).to_path_buf(),
        }
    }

    /// Computes a recipe from its text (which may differ from the file on disk: an editor's
    /// buffer). `path` says where it lives, for relative paths and the workspace.
    pub fn compute(&mut self, path: &Path, text: &str) -> Outcome {
        let mut o = self.compute_staged(path, text);
        self.assemble(&mut o);
        o
    }

    /// [`Engine::compute`] up to the built building and every diagnostic, without the GLB: the
    /// language server publishes the diagnostics first, then calls [`Engine::assemble`]. A panic
    /// inside (a defect of ours) becomes an outcome with an `internal-error` diagnostic and the
    /// [`Outcome::fault`]; what was kept for the recipe is dropped, so the next computation
    /// starts clean.
    pub fn compute_staged(&mut self, path: &Path, text: &str) -> Outcome {
        match crate::fault::catch_mut(|| self.stage(path, text)) {
            Ok(o) => o,
            Err(fault) => {
                self.forget(path);
                self.provided.clear();
                tracing::info!("{}: {fault}", path.display());
                let mut o = Outcome::of_fault(path, text, fault);
                // The recipe's own statements still say what it depends on (`watch` keeps
                // watching its shell), where they can be read without the part that failed.
                let (dir, workspace) = (dir_of(path).to_path_buf(), self.workspace_of(path));
                let (roles, params) = (&self.roles, &self.params);
                if let Ok((recipe, header)) = crate::fault::catch_mut(|| {
                    let (recipe, errors) = recipe::parse(text);
                    let (header, _) = check::check_recipe(&recipe, &errors, roles, params, &dir, &workspace);
                    (recipe, header)
                }) {
                    (o.recipe, o.header) = (recipe, header);
                }
                o
            }
        }
    }

    /// [`Engine::compute_staged`] without the guard.
    fn stage(&mut self, path: &Path, text: &str) -> Outcome {
        let start = Instant::now();
        let mut timings = BTreeMap::new();
        let mut out = Outcome::empty(path, text);
        if text.len() > self.settings.max_recipe_bytes {
            out.diagnostics.push(Diag {
                code: "recipe-too-large",
                severity: Severity::Error,
                span: Span { line: 1, col: 1, end_col: 1, start: 0, end: 0 },
                message: format!(
                    "the recipe is {} bytes; the limit is {} bytes",
                    text.len(),
                    self.settings.max_recipe_bytes
                ),
                slots: Vec::new(),
                related: Vec::new(),
            });
            return out;
        }
        let dir = dir_of(path).to_path_buf();
        let workspace = self.workspace_of(path);
        let (recipe, parse_errors) = recipe::parse(text);
        let (real_root, max) = (real_path(&workspace), self.settings.max_recipe_bytes);
        let read = |p: &Path| -> std::io::Result<String> {
            let meta = std::fs::metadata(p)?;
            if !meta.is_file() || meta.len() > max as u64 {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("not a regular file under {max} bytes"),
                ));
            }
            std::fs::read_to_string(p)
        };
        let allow_all = self.settings.allow_outside_shells;
        let allowed = |p: &Path| allow_all || check::inside(&real_root, &real_path(p));
        let expanded =
            recipe::include::expand(recipe, path, &recipe::include::Files { read: &read, allowed: &allowed });
        let recipe = expanded.recipe;
        out.included = expanded.files;
        let (header, diags) = check::check_recipe(&recipe, &parse_errors, &self.roles, &self.params, &dir, &workspace);
        let mut diags: Vec<Diag> = diags.into_iter().chain(expanded.diagnostics).map(Diag::from_check).collect();
        diags.extend(check::check_assets(&recipe, &self.lib, &self.roles).into_iter().map(Diag::from_check));
        timings.insert("check".into(), ms(start));
        out.output = Some(match &header.output {
            Some(o) => dir.join(&o.node),
            None => path.with_extension("glb"),
        });
        // The shell: cached by path, object and file stamp.
        if let Some(sh) = &header.shell {
            let t = Instant::now();
            match self.load_shell(&dir.join(&sh.node), &header, &workspace) {
                Ok((loaded, ran)) => {
                    out.encoder_ran = ran;
                    for (k, v) in &loaded.timings_ms {
                        timings.insert(k.to_string(), if ran { *v } else { 0.0 });
                    }
                    diags.extend(
                        check::check_slots(&recipe, loaded.shell.faces.len(), loaded.shell.edges.len())
                            .into_iter()
                            .map(Diag::from_check),
                    );
                    diags.extend(partition_diag(&header, &loaded.partition, loaded.partition_sizes.as_deref()));
                    diags.extend(up_diag(&header, loaded.up.as_ref()));
                    out.loaded = Some(loaded);
                }
                Err(d) => diags.push(*d),
            }
            timings.insert("shell".into(), ms(t));
        }
        out.recipe = recipe;
        out.header = header;
        let errors = diags.iter().any(|d| d.severity == Severity::Error);
        // A recipe that stops here still hears what its style words said (`check` reports it).
        if (errors || out.loaded.is_none())
            && let Some(st) = out.header.style.as_ref()
        {
            let reading = self.styles.reading(&st.node, &self.book, &self.params);
            diags.extend(check::style_unmatched(st, &reading.unmatched).map(Diag::from_check));
        }
        if let (Some(loaded), false) = (out.loaded.clone(), errors) {
            let t = Instant::now();
            let style = out.header.style.as_ref().map(|s| s.node.clone()).unwrap_or_default();
            let reading = self.styles.reading(&style, &self.book, &self.params);
            let mut at = attrs::resolve(
                &out.recipe,
                attrs::Proxied { shell: &loaded.shell, graph: &loaded.graph, pred: &loaded.pred },
                &self.roles,
                &self.params,
                reading.theta_r.clone(),
                &style,
            );
            let style_span =
                out.header.style.as_ref().or(out.header.shell.as_ref()).map(|s| s.span).unwrap_or_default();
            let warn = |code: &'static str, message: String| Diag {
                code,
                severity: Severity::Warning,
                span: style_span,
                message,
                slots: Vec::new(),
                related: Vec::new(),
            };
            // The project's LLM configuration, with the host the user allows (the user's own, else
            // the file's when it is loopback).
            let mut by_model = false;
            let config = match attrs::llm::find_config(&dir, &workspace) {
                Err(e) => {
                    diags.push(warn("llm-fallback", format!("{e}; the rules' attributes are used")));
                    None
                }
                Ok(c) => c,
            };
            let allowed = config
                .as_ref()
                .and_then(|(_, cfg)| self.llm_host_for(cfg).map(|host| attrs::llm::LlmConfig { host, ..cfg.clone() }));
            match &config {
                None => {}
                Some((file, cfg)) => {
                    if allowed.is_none() {
                        diags.push(warn("llm-host-refused", format!("{} names the Ollama host {}, which is not this machine; a project file may name only loopback — set the host in your own settings (--llm-host, or proxybuild.llmHost in the editor). The rules' attributes are used", file.display(), cfg.host)));
                    } else if let Some(cfg) = allowed.as_ref().filter(|c| c.model.is_some()) {
                        let t = Instant::now();
                        let contexts = representatives(&at, &loaded);
                        let (llm_theta, notes) = match attrs::llm::Ollama::new(&cfg.host, cfg.timeout_s) {
                            Ok(client) => {
                                let model_client = Memo { inner: &client, host: &cfg.host, memo: &self.llm_memo };
                                attrs::llm::attributes(
                                    &model_client,
                                    cfg,
                                    &style,
                                    &contexts,
                                    &reading.theta_r,
                                    &self.params,
                                )
                            }
                            Err(e) => (reading.theta_r.clone(), vec![format!("{e}; the rules' attributes are used")]),
                        };
                        diags.extend(notes.into_iter().map(|n| warn("llm-fallback", n)));
                        by_model = true;
                        at = attrs::resolve(
                            &out.recipe,
                            attrs::Proxied { shell: &loaded.shell, graph: &loaded.graph, pred: &loaded.pred },
                            &self.roles,
                            &self.params,
                            llm_theta,
                            &style,
                        );
                        timings.insert("llm".into(), ms(t));
                    }
                }
            }
            // What the rules did not understand, on the style line (a model reads every word).
            if !by_model && let Some(st) = out.header.style.as_ref() {
                at.unmatched = reading.unmatched.clone();
                diags.extend(check::style_unmatched(st, &at.unmatched).map(Diag::from_check));
            }
            timings.insert("attributes".into(), ms(t));
            // Φ_text from a dense embedding model, when the project's file names one.
            self.lib.text.dense = None;
            if let Some((cfg, model)) = allowed.as_ref().and_then(|c| c.embed_model.clone().map(|m| (c, m))) {
                let t = Instant::now();
                let queries: Vec<String> = at.theta_r.keys().map(|r| instantiate::role_text(&at, r)).collect();
                // The table of the last computation serves while it holds every text asked for.
                let kept = self
                    .dense_memo
                    .as_ref()
                    .filter(|(host, d)| {
                        *host == cfg.host
                            && d.model == model
                            && d.assets.len() == self.lib.assets.len()
                            && queries.iter().all(|q| d.texts.contains_key(q))
                    })
                    .map(|(_, d)| d.clone());
                let table = match kept {
                    Some(d) => Ok(d),
                    None => {
                        let asset_texts: Vec<String> = self.lib.assets.iter().map(|a| a.text.clone()).collect();
                        attrs::llm::Ollama::new(&cfg.host, cfg.timeout_s)
                            .and_then(|client| attrs::llm::dense_table(&client, cfg, &asset_texts, &queries))
                            .map(Arc::new)
                    }
                };
                match table {
                    Ok(d) => {
                        self.dense_memo = Some((cfg.host.clone(), d.clone()));
                        self.lib.text.dense = Some(d);
                    }
                    Err(e) => diags.push(warn(
                        "llm-fallback",
                        format!(
                            "embeddings from '{model}' at {} are unavailable ({e}); Φ_text uses the lexical model",
                            cfg.host
                        ),
                    )),
                }
                timings.insert("embed".into(), ms(t));
            }
            let shell_name =
                out.header.shell.as_ref().and_then(|s| Path::new(&s.node).file_name()).and_then(|n| n.to_str());
            crate::fault::test_trigger(out.header.object.as_ref().map(|o| o.node.as_str()), shell_name);
            let t = Instant::now();
            // The previous build of this recipe counts only if it was built on this very shell.
            let prev = self.last.get(path).filter(|(l, _)| Arc::ptr_eq(l, &loaded)).map(|(_, b)| b.clone());
            let b = instantiate::build_with(
                &loaded.shell,
                &loaded.graph,
                &at,
                &instantiate::Context {
                    lib: &self.lib,
                    roles: &self.roles,
                    params: &self.params,
                    opts: instantiate::Options {
                        detail: self.settings.detail.or(out.header.detail.as_ref().map(|d| d.node)).unwrap_or_default(),
                        ..self.settings.build
                    },
                },
                prev.as_deref(),
            );
            timings.insert("build".into(), ms(t));
            for d in &b.diagnostics {
                diags.push(place_model_diag(d, &out.recipe, &out.header, &loaded, &at));
            }
            out.glb_pending = true;
            let b = Arc::new(b);
            self.last.insert(path.to_path_buf(), (loaded, b.clone()));
            out.building = Some(b);
            out.attrs = Some(Arc::new(at));
        }
        diags.sort_by(|a, b| (a.span.line, a.span.col, a.code).cmp(&(b.span.line, b.span.col, b.code)));
        out.diagnostics = diags;
        timings.insert("total".into(), ms(start));
        out.timings_ms = timings;
        out
    }

    /// The GLB of a staged outcome's building (nothing for one that did not build). A panic in
    /// the writer leaves the outcome without a building or GLB, with an `internal-error`.
    pub fn assemble(&self, o: &mut Outcome) {
        let Some(b) = o.building.as_ref().filter(|_| o.glb_pending) else { return };
        let t = Instant::now();
        let stem = o.path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "building".into());
        let written =
            crate::fault::catch_mut(|| instantiate::glb::write_counted(b, &self.lib, &stem, self.settings.textures));
        let (bytes, budget) = match written {
            Ok(w) => w,
            Err(fault) => {
                tracing::info!("{}: {fault}", o.path.display());
                let f = Outcome::of_fault(&o.path, &o.text, fault);
                o.building = None;
                o.glb_pending = false;
                o.diagnostics.extend(f.diagnostics);
                o.fault = f.fault;
                return;
            }
        };
        o.glb = Some(bytes.into());
        o.budget = Some(budget);
        o.glb_pending = false;
        let glb_ms = ms(t);
        o.timings_ms.insert("glb".into(), glb_ms);
        if let Some(total) = o.timings_ms.get_mut("total") {
            *total += glb_ms;
        }
    }

    fn load_shell(&mut self, file: &Path, header: &Header, workspace: &Path) -> Result<(Arc<Loaded>, bool), Box<Diag>> {
        let span = header.shell.as_ref().map(|s| s.span).unwrap_or_default();
        let diag = |code: &'static str, message: String| {
            Box::new(Diag { code, severity: Severity::Error, span, message, slots: Vec::new(), related: Vec::new() })
        };
        if !self.settings.allow_outside_shells {
            // By the real paths, so a symbolic link cannot lead outside.
            let (real, root) = (real_path(file), real_path(workspace));
            if !check::inside(&root, &real) {
                return Err(diag(
                    "shell-outside-workspace",
                    format!(
                        "{} is outside the workspace {}; move it inside, or allow shells from outside in the settings",
                        file.display(),
                        workspace.display()
                    ),
                ));
            }
        }
        let object = header.object.as_ref().map(|o| o.node.clone());
        let meta = std::fs::metadata(file);
        let stamp = match &meta {
            Ok(m) => (m.len(), m.modified().ok()),
            Err(_) => (0, None),
        };
        if stamp.0 > self.settings.max_shell_bytes {
            return Err(diag(
                "shell-too-large",
                format!(
                    "{} is {} bytes; the limit is {} bytes",
                    file.display(),
                    stamp.0,
                    self.settings.max_shell_bytes
                ),
            ));
        }
        let reading =
            self.styles.reading(header.style.as_ref().map_or("", |s| s.node.as_str()), &self.book, &self.params);
        let (rhythm, evidence) = (reading.rhythm, &reading.evidence);
        let base = rhythm.apply(partition::PartitionOptions::default());
        let popts = header.partition_options(base);
        let sizes = popts.map(|o| {
            let from = if matches!(header.partition.as_ref().map(|p| &p.node), Some(recipe::Partition::Sizes { .. })) {
                match evidence.is_empty() {
                    true => "the recipe's sizes".to_string(),
                    false => format!("the recipe's sizes; the rest from {}", evidence.join(", ")),
                }
            } else if evidence.is_empty() {
                "the defaults".to_string()
            } else {
                evidence.join(", ")
            };
            let storeys = match o.storeys {
                Some(n) => format!("{n} storeys"),
                None => format!("storeys of {:.1} m", o.storey),
            };
            format!("{storeys}, bays of {:.1} m, windows {:.0}% of a bay ({from})", o.bay, 100.0 * o.window_share)
        });
        let k = ShellKey {
            path: file.to_path_buf(),
            object: object.clone(),
            partition: popts.map(|o| o.key()),
            up: header.up.as_ref().map(|u| u.node),
            scale: (header.scale.as_ref().map(|s| s.node.to_bits()), header.height.as_ref().map(|h| h.node.to_bits())),
        };
        if let (Some(l), Ok(_)) = (self.shells.get(&k), &meta)
            && l.stamp == stamp
        {
            return Ok((l.clone(), false));
        }
        self.shells.remove(&k);
        // A detailed shell is not cut whatever the sizes (the style's rhythm, the recipe's pins):
        // one cached for other sizes is this one.
        if let (Some(_), Ok(_)) = (k.partition, &meta) {
            let same = self.shells.iter().find(|(o, l)| {
                o.path == k.path
                    && o.object == k.object
                    && o.up == k.up
                    && o.scale == k.scale
                    && o.partition.is_some()
                    && l.stamp == stamp
                    && matches!(l.partition, Partitioned::Detailed)
            });
            if let Some((_, l)) = same {
                let l = l.clone();
                self.shells.insert(k, l.clone());
                return Ok((l, false));
            }
        }
        let up = header.up.as_ref().map_or(UpAxis::Auto, |u| u.node);
        // A glTF's buffers stay inside the workspace too.
        let root = (!self.settings.allow_outside_shells).then(|| workspace.to_path_buf());
        let opts = LoadOptions { object: object.clone(), up, root, ..Default::default() };
        let t = Instant::now();
        let provided = object.as_ref().and_then(|o| self.provided.remove(&(file.to_path_buf(), o.clone())));
        let shells = match provided {
            Some(s) => vec![s],
            None => shell::load(file, &opts).map_err(|e| {
                let d = check::shell_error(&e, header);
                Box::new(Diag::from_check(d))
            })?,
        };
        if let (Some(sh), true) = (&header.shell, shells.len() > 1 && object.is_none()) {
            return Err(Box::new(Diag::from_check(check::several_buildings(
                sh,
                shells.len(),
                shells[0].object.as_deref(),
            ))));
        }
        let Some(shell) = shells.into_iter().next() else {
            return Err(diag("shell-unreadable", format!("{}: no building in the file", file.display())));
        };
        let up = shell.up;
        let load_ms = ms(t);
        let t = Instant::now();
        let (shell, partition) = header.prepare(shell, base);
        let partition_ms = ms(t);
        let t = Instant::now();
        let graph = crate::graph::build(&shell);
        let graph_ms = ms(t);
        let t = Instant::now();
        let pred = self.model.predict_shell(&shell, &graph);
        let timings_ms = [("load", load_ms), ("partition", partition_ms), ("graph", graph_ms), ("predict", ms(t))];
        let l = Arc::new(Loaded {
            path: file.to_path_buf(),
            stamp,
            shell,
            graph,
            pred,
            partition,
            partition_sizes: sizes,
            up,
            timings_ms,
        });
        self.shells.insert(k, l.clone());
        Ok((l, true))
    }

    /// The Ollama host a project's config may use: the user's own setting, else the file's
    /// host when it is loopback; `None` when refused.
    fn llm_host_for(&self, cfg: &attrs::llm::LlmConfig) -> Option<String> {
        match &self.settings.llm_host {
            Some(h) => Some(h.clone()),
            None => attrs::llm::is_loopback(&cfg.host).then(|| cfg.host.clone()),
        }
    }

    /// Drops cached shells no recipe uses any more.
    pub fn drop_unused_shells(&mut self) {
        let used: Vec<*const Loaded> = self.last.values().map(|(l, _)| Arc::as_ptr(l)).collect();
        self.shells.retain(|_, l| used.contains(&Arc::as_ptr(l)));
    }
}

/// What `up auto` decided, on the `shell` line. For a file that does not say (OBJ): always when
/// it turned the shell Y up; when it kept Z, only where the shape leaned towards Y without
/// deciding it (a clear Z, or a box that could stand either way, needs no word). For a glTF
/// (which says Y): when its shape said Z and it was read so, or leaned that way undecided.
fn up_diag(header: &Header, up: Option<&shell::up::UpDetection>) -> Option<Diag> {
    let at = header.up.as_ref().map(|u| u.span).or(header.shell.as_ref().map(|s| s.span))?;
    let d = up?;
    let message = match (d.declared, d.axis) {
        (Some(UpAxis::Y), UpAxis::Z) => format!(
            "the file says Y is up (glTF), but its shape says Z (footprint at the bottom, roof slopes on top: score {:.2} against {:.2} for Y), so it was read as drawn, Z up (`up y` turns it as glTF says)",
            d.score_z, d.score_y
        ),
        (Some(_), _) if d.score_z >= shell::up::LEANS && !d.detected => format!(
            "the file says Y is up (glTF) and its shape does not decide it (Z scores {:.2}, Y {:.2}): Y up was kept (`up z` if it was drawn Z up)",
            d.score_z, d.score_y
        ),
        (Some(_), _) => return None,
        (None, UpAxis::Y) => format!(
            "the file does not say which axis is up; its shape says Y (footprint at the bottom, roof slopes on top: score {:.2} against {:.2} for Z), so it was turned Z up (`up z` keeps it as it is)",
            d.score_y, d.score_z
        ),
        (None, _) if d.score_y >= shell::up::LEANS => format!(
            "the file does not say which axis is up and its shape does not decide it (Y scores {:.2}, Z {:.2}): Z up was assumed (`up y` if it was exported Y up)",
            d.score_y, d.score_z
        ),
        _ => return None,
    };
    Some(Diag { code: "up-axis", severity: Severity::Info, span: at, message, slots: Vec::new(), related: Vec::new() })
}

/// What the facade subdivision did, on the `partition` line (else the `shell` line).
fn partition_diag(header: &Header, p: &Partitioned, cut_sizes: Option<&str>) -> Option<Diag> {
    let at = header.partition.as_ref().map(|p| p.span).or(header.shell.as_ref().map(|s| s.span))?;
    let sizes = matches!(header.partition.as_ref().map(|p| &p.node), Some(recipe::Partition::Sizes { .. }));
    let (code, severity, message) = match p {
        Partitioned::Cut(r) => (
            "partitioned",
            Severity::Info,
            format!(
                "the shell's coarse walls were cut into storeys and bays: {} walls cut into {} window and {} door faces ({} faces → {}), {}; face and edge ids refer to the cut shell (`partition off` keeps the shell as it is)",
                r.walls_cut,
                r.windows,
                r.doors,
                r.faces_in,
                r.faces_out,
                cut_sizes.unwrap_or("")
            ),
        ),
        Partitioned::Detailed if sizes => (
            "partitioned",
            Severity::Info,
            "the shell has openings of its own, so it is not partitioned and the sizes are not used".to_string(),
        ),
        Partitioned::Failed => (
            "partition-failed",
            Severity::Warning,
            "the shell's walls could not be cut into storeys and bays (degenerate geometry); it is used as it is"
                .to_string(),
        ),
        Partitioned::TooLarge { cells } => (
            "partition-failed",
            Severity::Warning,
            format!(
                "cutting the shell's walls would make {cells} storey × bay cells, more than {}: it is used as it is (is it in metres? `scale`, `height`)",
                partition::MAX_CELLS
            ),
        ),
        Partitioned::Off | Partitioned::Detailed => return None,
    };
    Some(Diag { code, severity, span: at, message, slots: Vec::new(), related: Vec::new() })
}

/// The path with symbolic links resolved as far as it exists (a missing file: its folder's real
/// path joined with its name), absolute.
fn real_path(p: &Path) -> PathBuf {
    if let Ok(r) = std::fs::canonicalize(p) {
        return r;
    }
    if let (Some(parent), Some(name)) = (p.parent(), p.file_name()) {
        let parent = if parent.as_os_str().is_empty() { Path::new(".") } else { parent };
        if let Ok(r) = std::fs::canonicalize(parent) {
            return r.join(name);
        }
    }
    std::env::current_dir().map(|c| c.join(p)).unwrap_or_else(|_| p.to_path_buf())
}

fn dir_of(p: &Path) -> &Path {
    p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// Writes the outcome's GLB atomically (creating its folder). Nothing is written when the recipe
/// had errors, so the last good file stays.
pub fn write_output(o: &Outcome) -> std::io::Result<Option<PathBuf>> {
    write_output_with(o, crate::io::Durability::Now)
}

/// [`write_output`] with the flush chosen by `durability` (`batch` defers it to one flush at
/// the end, checking a GLB's completeness on `--resume`).
pub fn write_output_with(o: &Outcome, durability: crate::io::Durability) -> std::io::Result<Option<PathBuf>> {
    let (Some(out), Some(glb)) = (&o.output, &o.glb) else { return Ok(None) };
    let bytes: std::borrow::Cow<[u8]> = match (OutputFormat::of(out), &o.building, &o.loaded) {
        (OutputFormat::Glb, ..) => (&glb[..]).into(),
        (f, Some(b), Some(l)) => {
            let object = l.shell.object.clone().unwrap_or_else(|| "building".into());
            let prov = &l.shell.provenance;
            match f {
                OutputFormat::CityJsonSeq => {
                    let frame = instantiate::cityjson::Frame::of(prov, b.origin);
                    let head = instantiate::cityjson::Document::new(frame, prov.crs.clone()).seq_header();
                    let line =
                        instantiate::cityjson::feature_line(&instantiate::cityjson::feature(b, prov, &object, frame));
                    [head, line].concat().into()
                }
                _ => instantiate::cityjson::document(b, prov, &object).into(),
            }
        }
        _ => return Ok(None),
    };
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    crate::io::write_renamed(out, &bytes, durability)?;
    Ok(Some(out.clone()))
}

/// What an output file holds, by its name: CityJSON (`.city.json`, `.json`), CityJSONSeq
/// (`.city.jsonl`, `.jsonl`), else GLB.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputFormat {
    Glb,
    CityJson,
    CityJsonSeq,
}

impl OutputFormat {
    pub fn of(path: &Path) -> OutputFormat {
        match crate::shell::Format::from_name(path) {
            Some(crate::shell::Format::CityJson) => OutputFormat::CityJson,
            Some(crate::shell::Format::CityJsonSeq) => OutputFormat::CityJsonSeq,
            _ => OutputFormat::Glb,
        }
    }
}

/// Per role among the active slots, the context of its representative slot (the largest face,
/// the longest edge; the lowest id on ties) for the LLM's prompt.
fn representatives(at: &Attributes, l: &Loaded) -> Vec<(String, attrs::llm::SlotContext)> {
    let mut best: BTreeMap<String, (f64, attrs::llm::SlotContext)> = BTreeMap::new();
    for s in &at.slots {
        let (size, ctx) = match s.kind {
            SlotKind::Face => {
                let f = &l.graph.faces[s.id];
                (
                    f.area,
                    attrs::llm::SlotContext {
                        slot_id: format!("face_{:03}", s.id),
                        center: f.centre.to_array(),
                        normal: f.normal.to_array(),
                        width_u: f.width_u,
                        height_v: f.height_v,
                    },
                )
            }
            SlotKind::Edge => {
                let e = &l.graph.edges[s.id];
                (
                    e.length,
                    attrs::llm::SlotContext {
                        slot_id: format!("edge_{:03}", s.id),
                        center: ((e.a + e.b) / 2.0).to_array(),
                        normal: e.direction.to_array(),
                        width_u: e.length,
                        height_v: 0.0,
                    },
                )
            }
        };
        if best.get(&s.role).is_none_or(|(b, _)| size > *b) {
            best.insert(s.role.clone(), (size, ctx));
        }
    }
    best.into_iter().map(|(r, (_, c))| (r, c)).collect()
}

/// A loaded shell's cache key: everything the recipe says about how it is read (exact bits for
/// numbers). The file's stamp is checked on every use.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct ShellKey {
    path: PathBuf,
    object: Option<String>,
    /// The facade subdivision's storey and bay; none for `partition off`.
    partition: Option<[u64; 6]>,
    up: Option<UpAxis>,
    /// `scale` and `height`.
    scale: (Option<u64>, Option<u64>),
}

/// LLM answers and failures by (host, model, system prompt, prompt), with when they came.
type LlmMemo = Mutex<BTreeMap<(String, String, String, String), (Instant, Result<String, String>)>>;

/// The engine's memory of LLM answers in front of a client.
struct Memo<'a> {
    inner: &'a dyn attrs::llm::Generate,
    host: &'a str,
    memo: &'a LlmMemo,
}

impl attrs::llm::Generate for Memo<'_> {
    fn generate(&self, model: &str, system: &str, prompt: &str, schema: &serde_json::Value) -> Result<String, String> {
        let k = (self.host.to_string(), model.to_string(), system.to_string(), prompt.to_string());
        if let Some((at, r)) = self.memo.lock().ok().and_then(|m| m.get(&k).cloned())
            && (r.is_ok() || at.elapsed().as_secs() < 60)
        {
            return r;
        }
        let r = self.inner.generate(model, system, prompt, schema);
        if let Ok(mut m) = self.memo.lock() {
            m.insert(k, (Instant::now(), r.clone()));
        }
        r
    }
}

/// The slot a model diagnostic names (`face 12`).
pub fn parse_slot(label: &str) -> Option<(SlotKind, usize)> {
    let (k, id) = label.split_once(' ')?;
    let kind = match k {
        "face" => SlotKind::Face,
        "edge" => SlotKind::Edge,
        _ => return None,
    };
    Some((kind, id.parse().ok()?))
}

/// Whether a statement's selector takes the slot.
fn selects(sel: &recipe::Selector, kind: SlotKind, id: usize, loaded: &Loaded) -> bool {
    if sel.kind != kind {
        return false;
    }
    match &sel.which {
        Which::Ids(items) => items.iter().any(|it| match it.node {
            IdItem::One(i) => i as usize == id,
            IdItem::Range(a, b) => (a as usize..=b as usize).contains(&id),
        }),
        Which::Where(_) => attrs::select(sel, &loaded.shell, &loaded.graph).contains(&id),
    }
}

/// The statements of the recipe that bear on a slot: those naming it (overrides, asset and slot
/// pins), then the pins of its role.
pub fn statements_for(
    recipe: &Recipe,
    kind: SlotKind,
    id: usize,
    role: &str,
    loaded: &Loaded,
) -> (Vec<Span>, Vec<Span>) {
    let (mut own, mut role_pins) = (Vec::new(), Vec::new());
    for st in &recipe.statements {
        match &st.stmt {
            Stmt::Role { selector, .. } | Stmt::Asset { selector, .. } | Stmt::Pin { selector: Some(selector), .. }
                if selects(&selector.node, kind, id, loaded) =>
            {
                own.push(st.span)
            }
            Stmt::Pin { selector: None, role: r, .. } if r.node == role => role_pins.push(st.span),
            _ => {}
        }
    }
    (own, role_pins)
}

/// A model diagnostic on the line of the override or pin that caused it (the last statement
/// naming its slot, else the last pin of its role), else on the `shell` line.
fn place_model_diag(
    d: &instantiate::Diagnostic,
    recipe: &Recipe,
    header: &Header,
    loaded: &Loaded,
    at: &Attributes,
) -> Diag {
    let shell_span = header.shell.as_ref().map(|s| s.span).unwrap_or_default();
    let slot = d.slot.as_deref().and_then(parse_slot);
    let role = slot
        .and_then(|(k, i)| at.slots.iter().find(|s| s.kind == k && s.id == i))
        .map(|s| s.role.clone())
        .unwrap_or_default();
    let (own, pins) = slot.map(|(k, i)| statements_for(recipe, k, i, &role, loaded)).unwrap_or_default();
    let span = own.last().or(pins.last()).copied().unwrap_or(shell_span);
    let mut related: Vec<(Span, String)> = own
        .iter()
        .chain(&pins)
        .filter(|s| **s != span)
        .map(|s| (*s, "also applies to this slot".to_string()))
        .collect();
    if span != shell_span {
        related.push((shell_span, "the shell the slot belongs to".into()));
    }
    let severity = if d.severity == "error" { Severity::Error } else { Severity::Warning };
    Diag { code: d.code, severity, span, message: d.message.clone(), slots: d.slot.iter().cloned().collect(), related }
}

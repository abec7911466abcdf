//! `proxybuild batch`: every building of cities (CityJSON, CityJSONSeq streams, CityGML, any
//! shell file, folders of them) built with one style or a template recipe: one GLB per building
//! and a report line each, the stages those of `build` (the engine), on `--jobs` threads.
//!
//! Reading is one thread, in input order, handing built shells to the workers through a bounded
//! channel, so the memory is that of the buildings in flight (a CityJSONSeq stream is read one
//! feature at a time; other formats a file at a time). The report is written in input order,
//! whatever the thread count, and every output goes to a temporary file renamed into place, so a
//! kill never leaves a half file. The GLBs are flushed to disk once, at the end, not one `fsync`
//! each; `--resume` trusts a GLB whose header gives its length (a power cut can leave one short).

use std::collections::{BTreeMap, HashSet};
use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use std::sync::Arc;

use clap::Args;
use serde::Serialize;

use super::{Failure, ModelArgs, print_out};
use proxybuild::attrs::style_by::StyleRules;
use proxybuild::instantiate::cityjson::{self, Feature, Frame};
use proxybuild::shell::{self, LoadOptions, Shell};

#[derive(Args)]
pub struct BatchArgs {
    /// Inputs: CityJSON (.city.json), CityJSONSeq (.city.jsonl, or `-` for stdin), CityGML, OBJ,
    /// glTF, or folders of them (read in name order).
    #[arg(required = true, num_args = 1..)]
    pub inputs: Vec<PathBuf>,
    /// The folder the outputs and `report.jsonl` go to (made if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// The style text for every building.
    #[arg(long, conflicts_with_all = ["recipe", "style_by"])]
    pub style: Option<String>,
    /// A template recipe: its statements apply to every building; its `shell`, `object` and
    /// `output` are filled in per building.
    #[arg(long, conflicts_with = "style_by")]
    pub recipe: Option<PathBuf>,
    /// Rules mapping a building's attributes (CityJSON `attributes`, with its parents') to its
    /// style text (TOML, `docs/batch.md`).
    #[arg(long)]
    pub style_by: Option<PathBuf>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Skip buildings whose output exists (outputs are renamed into place when complete).
    #[arg(long)]
    pub resume: bool,
    /// A folder of extra catalog files.
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// A folder of extra style files.
    #[arg(long)]
    pub styles: Option<PathBuf>,
    /// CityJSON level of detail (e.g. 2.2); default the highest 3D LoD of each object.
    #[arg(long)]
    pub lod: Option<String>,
    /// What to write: `glb` (a GLB per building), `cityjson` (per input, its buildings at LoD 3:
    /// INPUT.city.json, or INPUT.city.jsonl for a CityJSONSeq stream), or both.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "glb")]
    pub format: Vec<OutFormat>,
    /// Bake the procedural textures into every GLB, as `build` does. Off by default: a city's
    /// GLBs stay light (the maps are ~0.6 MB a building, 4× a 3D BAG building's GLB, and cost a
    /// third of the throughput).
    #[arg(long)]
    pub textures: bool,
    /// The level of detail of every building: low (frames, panes and shafts: a light city
    /// tile), medium (as `build`) or high.
    #[arg(long, default_value = "medium", value_parser = super::build::parse_detail)]
    pub detail: proxybuild::instantiate::Detail,
    #[command(flatten)]
    pub model: ModelArgs,
    /// The summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutFormat {
    Glb,
    Cityjson,
}

/// One building's line in `report.jsonl`.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ReportLine {
    /// The object id (CityJSON / CityGML id, OBJ object, glTF node), or the file for a file
    /// that could not be read.
    pub id: String,
    pub input: String,
    /// `ok`, `failed` or `skipped` (`--resume`, the output exists).
    pub state: &'static str,
    /// With `--style-by`: the style text the rules gave (empty: none matched, no default) and
    /// the rules (1-based) that matched.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub style: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rules: Option<Vec<usize>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output: Option<String>,
    /// With `--format cityjson`: the CityJSON file of its input, which holds it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cityjson: Option<String>,
    pub slots: usize,
    pub placed: usize,
    pub fallback: usize,
    pub infeasible: usize,
    pub ncr: f64,
    /// Triangles drawn (every instance) at the run's `--detail`.
    pub triangles: usize,
    pub ms: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Milliseconds per stage (read, load, partition, graph, predict, attributes, build, glb,
    /// write, cityjson), for the summary (not in the report: times differ run to run).
    #[serde(skip)]
    pub stages: Vec<(String, f64)>,
    /// The building as CityJSON, for its input's file (not in the report).
    #[serde(skip)]
    pub feature: Option<Feature>,
    #[serde(skip)]
    pub sink: Option<Arc<CityJsonOut>>,
}

/// Where an input's buildings go as CityJSON, in one frame.
#[derive(Debug)]
pub struct CityJsonOut {
    path: PathBuf,
    stream: bool,
    frame: Frame,
    crs: Option<String>,
}

/// A building on its way to a worker.
struct Work {
    seq: usize,
    input: PathBuf,
    id: String,
    /// The output's file name (without folder), unique in this run.
    name: String,
    shell: Result<Shell, String>,
    /// The object's attributes (for `--style-by`).
    attributes: serde_json::Map<String, serde_json::Value>,
    /// Its input's CityJSON output (`--format cityjson`).
    sink: Option<Arc<CityJsonOut>>,
    /// How long the reader took to read it and make its shell.
    read_ms: f64,
}

/// What a batch run did.
pub struct Outcome {
    pub out: PathBuf,
    pub report: PathBuf,
    pub summary: Summary,
    pub seconds: f64,
}

pub fn run(a: BatchArgs) -> Result<(), Failure> {
    let Outcome { out, report: report_path, summary, seconds: secs } = execute(&a)?;
    let text = format!(
        "{}: {} buildings: {} ok, {} failed, {} skipped in {:.1} s ({:.1} buildings/s); report {}\n",
        out.display(),
        summary.total,
        summary.ok,
        summary.failed,
        summary.skipped,
        secs,
        summary.total as f64 / secs.max(1e-9),
        report_path.display()
    );
    if a.json {
        let v = serde_json::json!({
            "out": out.display().to_string(), "report": report_path.display().to_string(),
            "buildings": summary.total, "ok": summary.ok, "failed": summary.failed, "skipped": summary.skipped,
            "seconds": (secs * 1000.0).round() / 1000.0,
        });
        print_out(&(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"))?;
    } else {
        print_out(&text)?;
    }
    if summary.failed > 0 {
        return Err(Failure {
            code: 1,
            error: anyhow::anyhow!(
                "{} of {} buildings failed (see {})",
                summary.failed,
                summary.total,
                report_path.display()
            ),
        });
    }
    Ok(())
}

/// Every building of the inputs through the engine, as `batch` does; prints nothing.
pub fn execute(a: &BatchArgs) -> Result<Outcome, Failure> {
    let usage = |m: String| Failure { code: 2, error: anyhow::anyhow!(m) };
    if a.style.is_none() && a.recipe.is_none() && a.style_by.is_none() {
        return Err(usage(
            "give the style of every building: --style TEXT, --recipe TEMPLATE.proxy or --style-by RULES.toml".into(),
        ));
    }
    let rules = match &a.style_by {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| usage(format!("{}: {e}", p.display())))?;
            Some(StyleRules::parse(&text).map_err(|e| usage(format!("{}: {e}", p.display())))?)
        }
        None => None,
    };
    let template = match &a.recipe {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).map_err(|e| usage(format!("{}: cannot read recipe: {e}", p.display())))?;
            template_body(&text)
        }
        None => a.style.as_deref().map(|s| format!("style \"{}\"\n", escape(s))).unwrap_or_default(),
    };
    std::fs::create_dir_all(&a.out).map_err(|e| usage(format!("{}: {e}", a.out.display())))?;
    let out = a.out.canonicalize().map_err(|e| usage(format!("{}: {e}", a.out.display())))?;
    let inputs = expand(&a.inputs).map_err(usage)?;
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    // The engines load before any building is read, so a bad model or asset folder stops here.
    let settings = proxybuild::engine::Settings {
        allow_outside_shells: true,
        workspace: Some(out.clone()),
        textures: a.textures,
        detail: Some(a.detail),
        ..Default::default()
    };
    let mut engines = Vec::with_capacity(jobs);
    for _ in 0..jobs {
        engines.push(super::engine(a.assets.as_deref(), a.styles.as_deref(), &a.model, settings.clone())?);
    }
    let start = Instant::now();
    let opts = LoadOptions { lod: a.lod.clone(), ..Default::default() };
    let (work_tx, work_rx) = mpsc::sync_channel::<Work>(2 * jobs);
    let work_rx = std::sync::Mutex::new(work_rx);
    let (done_tx, done_rx) = mpsc::channel::<(usize, ReportLine)>();
    let report_path = out.join("report.jsonl");
    let summary = std::thread::scope(|scope| -> Result<Summary, Failure> {
        for mut engine in engines {
            let (rx, tx, template, out, rules) = (&work_rx, done_tx.clone(), &template, &out, rules.as_ref());
            let (resume, glb) = (a.resume, a.format.contains(&OutFormat::Glb));
            scope.spawn(move || {
                let mut work = move || loop {
                    let next = rx.lock().ok().and_then(|r| r.recv().ok());
                    let Some(w) = next else { break };
                    let seq = w.seq;
                    let line = build_one(&mut engine, w, template, rules, out, Outputs { glb, resume });
                    if tx.send((seq, line)).is_err() {
                        break;
                    }
                };
                // The workers already keep the cores busy: each building's prediction runs on
                // its worker alone (a one-thread pool) rather than cut across the shared pool.
                match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
                    Ok(pool) => pool.install(work),
                    Err(_) => work(),
                }
            });
        }
        drop(done_tx);
        let writer = scope.spawn(|| write_report(&report_path, done_rx));
        read_inputs(&inputs, &opts, work_tx, a.format.contains(&OutFormat::Cityjson).then_some(out.as_path()));
        writer.join().map_err(|_| Failure { code: 1, error: anyhow::anyhow!("the report writer stopped") })?
    })?;
    Ok(Outcome { out, report: report_path, summary, seconds: start.elapsed().as_secs_f64() })
}

/// Counts of a run, and the stage times of the buildings built.
#[derive(Default)]
pub struct Summary {
    pub total: usize,
    pub ok: usize,
    pub failed: usize,
    pub skipped: usize,
    /// Per stage: milliseconds summed over the buildings built, in first-seen order.
    pub stage_ms: Vec<(String, f64)>,
}

impl Summary {
    fn add_stages(&mut self, stages: &[(String, f64)]) {
        for (k, v) in stages {
            match self.stage_ms.iter_mut().find(|(n, _)| n == k) {
                Some((_, sum)) => *sum += v,
                None => self.stage_ms.push((k.clone(), *v)),
            }
        }
    }
}

/// The template recipe's text with its `shell`, `object` and `output` statements blanked (spaces,
/// so its line and column numbers stay those of the file); a building's are appended.
fn template_body(text: &str) -> String {
    let (recipe, _) = proxybuild::recipe::parse(text);
    let mut bytes = text.as_bytes().to_vec();
    for st in &recipe.statements {
        use proxybuild::recipe::Stmt;
        if matches!(st.stmt, Stmt::Shell(_) | Stmt::Object(_) | Stmt::Output(_)) {
            for b in &mut bytes[st.span.start..st.span.end.min(text.len())] {
                if *b != b'\n' {
                    *b = b' ';
                }
            }
        }
    }
    let mut body = String::from_utf8_lossy(&bytes).into_owned();
    if !body.ends_with('\n') {
        body.push('\n');
    }
    body
}

/// A recipe string literal's contents.
fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n").replace('\t', "\\t")
}

/// Folders expanded into their shell files, in name order; `-` kept (stdin).
fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in inputs {
        if p.as_os_str() == "-" || !p.is_dir() {
            out.push(p.clone());
            continue;
        }
        let mut inner: Vec<PathBuf> = std::fs::read_dir(p)
            .map_err(|e| format!("{}: {e}", p.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|f| f.is_file() && is_shell_name(f))
            .collect();
        inner.sort();
        out.extend(inner);
    }
    Ok(out)
}

fn is_shell_name(f: &Path) -> bool {
    shell::Format::from_name(f).is_some()
}

fn is_stream(f: &Path) -> bool {
    f.as_os_str() == "-" || shell::Format::from_name(f) == Some(shell::Format::CityJsonSeq)
}

/// A building as read: its id, its shell (or why not), its attributes.
type Built = (String, Result<Shell, String>, serde_json::Map<String, serde_json::Value>);

/// The reading thread's state: what it has sent, and the CityJSON output of the input it reads.
struct Reader<'a> {
    tx: mpsc::SyncSender<Work>,
    seq: usize,
    names: HashSet<String>,
    /// `--format cityjson`: the output folder, the output names used, the current input's.
    cityjson: Option<&'a Path>,
    stems: HashSet<String>,
    sink: Option<Arc<CityJsonOut>>,
}

impl Reader<'_> {
    fn start(&mut self) {
        self.sink = None;
    }

    /// Hands a building to the workers; false when they are gone. The first building read from
    /// an input sets its CityJSON output's frame: the file's own `translate`, else its origin.
    fn send(&mut self, input: &Path, (id, shell, attributes): Built, read_ms: f64) -> bool {
        if let (Some(out), None, Ok(s)) = (self.cityjson, &self.sink, &shell) {
            let stream = is_stream(input);
            let stem = if input.as_os_str() == "-" { "stdin".to_string() } else { input_stem(input) };
            let ext = if stream { "city.jsonl" } else { "city.json" };
            let name = unique_name(&format!("{stem}.{ext}"), &mut self.stems);
            self.sink = Some(Arc::new(CityJsonOut {
                path: out.join(name),
                stream,
                frame: Frame::of(&s.provenance, s.origin),
                crs: s.provenance.crs.clone(),
            }));
        }
        let name = unique_name(&id, &mut self.names);
        let sink = self.sink.clone();
        let w = Work { seq: self.seq, input: input.to_path_buf(), id, name, shell, attributes, sink, read_ms };
        self.seq += 1;
        self.tx.send(w).is_ok()
    }
}

/// An input's name without its folder and its shell extension (`tile.city.json` → `tile`).
fn input_stem(input: &Path) -> String {
    let name = input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let lower = name.to_lowercase();
    for ext in [".city.jsonl", ".city.json", ".cityjson", ".cjseq", ".jsonl", ".json", ".citygml", ".gml", ".xml"] {
        if lower.ends_with(ext) && lower.len() > ext.len() {
            return name[..name.len() - ext.len()].to_string();
        }
    }
    input.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or(name)
}

/// Reads every input in order and hands its buildings to the workers; a file or feature that
/// cannot be read becomes a failed building.
fn read_inputs(inputs: &[PathBuf], opts: &LoadOptions, tx: mpsc::SyncSender<Work>, cityjson: Option<&Path>) {
    let mut r = Reader { tx, seq: 0, names: HashSet::new(), cityjson, stems: HashSet::new(), sink: None };
    let build = |mut raw: shell::RawShell, input: &Path| -> Built {
        let id = raw.object.clone().unwrap_or_else(|| "building".into());
        let attributes = std::mem::take(&mut raw.attributes);
        let s = shell::topology::build_shell(raw, opts.weld_relative).map_err(|k| {
            proxybuild::LoadError::new(input, Some(proxybuild::error::Location::Object(id.clone())), k).to_string()
        });
        (id, s, attributes)
    };
    let unread = |id: String, e: String| -> Built { (id, Err(e), Default::default()) };
    // Each building's read time: its share of the parse, and its own shell.
    let send_all = |r: &mut Reader<'_>, input: &Path, raws: Vec<shell::RawShell>, parse_ms: f64| {
        let share = parse_ms / raws.len().max(1) as f64;
        raws.into_iter().all(|raw| {
            let t = Instant::now();
            let built = build(raw, input);
            r.send(input, built, share + proxybuild::engine::ms(t))
        })
    };
    for input in inputs {
        r.start();
        if is_stream(input) {
            let reader: Box<dyn BufRead> = if input.as_os_str() == "-" {
                Box::new(std::io::BufReader::new(std::io::stdin()))
            } else {
                match std::fs::File::open(input) {
                    Ok(f) => Box::new(std::io::BufReader::with_capacity(1 << 16, f)),
                    Err(e) => {
                        r.send(input, unread(input.display().to_string(), format!("{}: {e}", input.display())), 0.0);
                        continue;
                    }
                }
            };
            let mut seq = match shell::cityjson::SeqReader::new(input, reader, opts) {
                Ok(s) => s,
                Err(e) => {
                    r.send(input, unread(input.display().to_string(), e.to_string()), 0.0);
                    continue;
                }
            };
            let mut t = Instant::now();
            while let Some((line, feature)) = seq.next_feature() {
                let parse_ms = proxybuild::engine::ms(t);
                let sent = match feature {
                    Ok(raws) => send_all(&mut r, input, raws, parse_ms),
                    Err(e) => r.send(input, unread(format!("{}:{line}", input.display()), e.to_string()), parse_ms),
                };
                if !sent {
                    return;
                }
                t = Instant::now();
            }
            continue;
        }
        let t = Instant::now();
        let sent = match shell::read_raw(input, opts) {
            Ok(raws) => send_all(&mut r, input, raws, proxybuild::engine::ms(t)),
            Err(e) => r.send(input, unread(input.display().to_string(), e.to_string()), proxybuild::engine::ms(t)),
        };
        if !sent {
            return;
        }
    }
}

/// A file name for a building's output: its id with every character but letters, digits, `.`,
/// `_` and `-` replaced by `_`, and a number added when another building of this run has it.
fn unique_name(id: &str, used: &mut HashSet<String>) -> String {
    let mut base: String =
        id.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
    if base.is_empty() || base.starts_with('.') {
        base.insert(0, '_');
    }
    // A number goes before a CityJSON extension (`tile-2.city.json`).
    let (stem, ext) = match [".city.jsonl", ".city.json"].iter().find(|e| base.len() > e.len() && base.ends_with(*e)) {
        Some(e) => (&base[..base.len() - e.len()], *e),
        None => (base.as_str(), ""),
    };
    let mut name = base.clone();
    let mut k = 2;
    while !used.insert(name.clone()) {
        name = format!("{stem}-{k}{ext}");
        k += 1;
    }
    name
}

/// What a worker writes.
#[derive(Clone, Copy)]
struct Outputs {
    glb: bool,
    resume: bool,
}

/// One building through the engine: the recipe is the template with the building's shell,
/// object and output; the GLB written atomically, the CityJSON feature handed to the report
/// writer. With `--resume` a building is skipped when every output it goes to exists (its GLB,
/// whole;
/// its input's CityJSON file, renamed into place only once the input is done).
fn build_one(
    engine: &mut proxybuild::engine::Engine,
    w: Work,
    template: &str,
    rules: Option<&StyleRules>,
    out: &Path,
    outputs: Outputs,
) -> ReportLine {
    let t = Instant::now();
    let glb = out.join(format!("{}.glb", w.name));
    let mut line = ReportLine {
        id: w.id.clone(),
        input: w.input.display().to_string(),
        output: outputs.glb.then(|| glb.display().to_string()),
        cityjson: w.sink.as_ref().map(|s| s.path.display().to_string()),
        sink: w.sink.clone(),
        ..Default::default()
    };
    let failed = |mut line: ReportLine, e: String| {
        line.state = "failed";
        line.output = None;
        line.cityjson = None;
        line.error = Some(e);
        line.ms = ms(t);
        line
    };
    if outputs.resume && (!outputs.glb || glb_complete(&glb)) && w.sink.as_ref().is_none_or(|s| s.path.is_file()) {
        line.state = "skipped";
        return line;
    }
    let shell = match w.shell {
        Ok(s) => s,
        Err(e) => return failed(line, e),
    };
    let provenance = w.sink.as_ref().map(|_| shell.provenance.clone());
    let recipe_path = out.join(format!("{}.proxy", w.name));
    // The recipe (in the output folder) names its shell by an absolute path; stdin by a name in
    // the output folder that no file has: the shell is handed over, never read.
    let file = match w.input.as_os_str() == "-" {
        true => out.join("-stdin-"),
        false => std::path::absolute(&w.input).unwrap_or_else(|_| w.input.clone()),
    };
    let style = rules.map(|r| r.style_for(&w.attributes).unwrap_or_default());
    let style_line = match &style {
        Some((s, _)) if !s.is_empty() => format!("style \"{}\"\n", escape(s)),
        _ => String::new(),
    };
    if let Some((s, hits)) = style {
        line.style = Some(s);
        line.rules = Some(hits);
    }
    let text = format!(
        "{template}{style_line}shell \"{}\"\nobject \"{}\"\noutput \"{}.glb\"\n",
        escape(&file.display().to_string()),
        escape(&w.id),
        escape(&w.name)
    );
    engine.provide_shell(&file, &w.id, shell);
    let o = engine.compute(&recipe_path, &text);
    engine.forget(&recipe_path);
    engine.drop_unused_shells();
    line.stages.push(("read".into(), w.read_ms));
    for stage in ["load", "partition", "graph", "predict", "attributes", "build", "glb"] {
        if let Some(v) = o.timings_ms.get(stage) {
            line.stages.push((stage.into(), *v));
        }
    }
    let errors: Vec<String> = o
        .diagnostics
        .iter()
        .filter(|d| d.severity == proxybuild::recipe::check::Severity::Error)
        .map(|d| format!("{}: {}", d.code, d.message))
        .collect();
    let Some(b) = o.building.clone().filter(|_| errors.is_empty()) else {
        return failed(line, if errors.is_empty() { "nothing was built".into() } else { errors.join("; ") });
    };
    if outputs.glb {
        let t = Instant::now();
        let mut o = o;
        o.output = Some(glb.clone());
        if let Err(e) = proxybuild::engine::write_output_with(&o, proxybuild::io::Durability::Deferred) {
            return failed(line, format!("{}: {e}", glb.display()));
        }
        line.stages.push(("write".into(), proxybuild::engine::ms(t)));
    }
    if let (Some(sink), Some(p)) = (&w.sink, &provenance) {
        let t = Instant::now();
        line.feature = Some(cityjson::feature(&b, p, &w.id, sink.frame));
        line.stages.push(("cityjson".into(), proxybuild::engine::ms(t)));
    }
    let counts = proxybuild::instantiate::summary(&b);
    line.state = "ok";
    line.slots = b.slots.len();
    line.placed = counts.get("placed").copied().unwrap_or(0);
    line.fallback = counts.get("fallback").copied().unwrap_or(0);
    line.infeasible = counts.get("infeasible").copied().unwrap_or(0);
    line.triangles = b.triangle_count();
    line.ncr = proxybuild::geom::round6(b.ncr);
    line.ms = ms(t);
    line
}

/// Whether `p` is a whole GLB: its header's magic and total length are those of the file. A GLB
/// is renamed into place only when written, but is flushed to disk only at the end of the batch,
/// so after a power cut one can exist empty or short; `--resume` builds such a one again.
fn glb_complete(p: &Path) -> bool {
    use std::io::Read;
    let Ok(mut f) = std::fs::File::open(p) else { return false };
    let mut h = [0u8; 12];
    let Ok(meta) = f.metadata() else { return false };
    f.read_exact(&mut h).is_ok()
        && &h[..4] == b"glTF"
        && u64::from(u32::from_le_bytes([h[8], h[9], h[10], h[11]])) == meta.len()
}

/// Milliseconds since `t`, to 0.1 ms (the report's precision).
fn ms(t: Instant) -> f64 {
    (proxybuild::engine::ms(t) * 10.0).round() / 10.0
}

/// Writes the report lines in input order as they come (a later building's line waits for the
/// earlier ones), with a progress bar on a terminal and a log line every 100 buildings otherwise.
fn write_report(path: &Path, rx: mpsc::Receiver<(usize, ReportLine)>) -> Result<Summary, Failure> {
    let fail = |e: std::io::Error| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", path.display()) };
    let tmp = path.with_extension("jsonl.tmp");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(fail)?);
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new_spinner();
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {pos} buildings ({per_sec}) {msg} [{elapsed}]")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        );
        b
    });
    let mut pending: BTreeMap<usize, ReportLine> = BTreeMap::new();
    let mut next = 0usize;
    let mut s = Summary::default();
    let start = Instant::now();
    let mut city: Option<OpenCityJson> = None;
    for (seq, line) in rx {
        pending.insert(seq, line);
        while let Some(mut line) = pending.remove(&next) {
            next += 1;
            s.total += 1;
            if let Some(sink) = line.sink.take() {
                if city.as_ref().is_some_and(|c| !Arc::ptr_eq(&c.sink, &sink)) {
                    city.take().map(OpenCityJson::finish).transpose()?;
                }
                let c = city.get_or_insert_with(|| OpenCityJson::new(sink));
                c.skipped |= line.state == "skipped";
                if let Some(f) = line.feature.take() {
                    c.add(f)?;
                }
            }
            s.add_stages(&line.stages);
            match line.state {
                "ok" => s.ok += 1,
                "skipped" => s.skipped += 1,
                _ => {
                    s.failed += 1;
                    let e = line.error.as_deref().unwrap_or("failed");
                    match e.contains(&line.id) {
                        true => tracing::warn!("{e}"),
                        false => tracing::warn!("{}: {e}", line.id),
                    }
                }
            }
            serde_json::to_writer(&mut f, &line).map_err(|e| fail(e.into()))?;
            f.write_all(b"\n").map_err(fail)?;
            match &bar {
                Some(b) => {
                    b.set_position(s.total as u64);
                    b.set_message(format!("{} failed", s.failed));
                }
                None if s.total % 100 == 0 => eprintln!(
                    "batch: {} buildings ({} failed), {:.1}/s",
                    s.total,
                    s.failed,
                    s.total as f64 / start.elapsed().as_secs_f64().max(1e-9)
                ),
                None => {}
            }
        }
    }
    if let Some(c) = city {
        c.finish()?;
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    f.flush().map_err(fail)?;
    drop(f);
    // The GLBs were left to the kernel (`Durability::Deferred`): one flush for all of them,
    // before the report that lists them is renamed into place.
    proxybuild::io::sync_filesystem(path.parent().unwrap_or(Path::new("."))).map_err(fail)?;
    std::fs::rename(&tmp, path).map_err(fail)?;
    Ok(s)
}

/// An input's CityJSON output being written, in input order: a stream's features go to its
/// temporary file as they come (the parts of one building joined into one feature), a file's are
/// gathered into one document; either is renamed into place when the input is done. An input
/// some of whose buildings were skipped (`--resume`) keeps the file it has.
struct OpenCityJson {
    sink: Arc<CityJsonOut>,
    skipped: bool,
    doc: cityjson::Document,
    stream: Option<std::io::BufWriter<std::fs::File>>,
    pending: Option<Feature>,
    features: usize,
}

impl OpenCityJson {
    fn new(sink: Arc<CityJsonOut>) -> OpenCityJson {
        let doc = cityjson::Document::new(sink.frame, sink.crs.clone());
        OpenCityJson { sink, skipped: false, doc, stream: None, pending: None, features: 0 }
    }

    fn tmp(&self) -> PathBuf {
        let mut name = self.sink.path.file_name().unwrap_or_default().to_os_string();
        name.push(".tmp");
        self.sink.path.with_file_name(name)
    }

    fn fail(&self, e: std::io::Error) -> Failure {
        Failure { code: 1, error: anyhow::anyhow!("{}: {e}", self.sink.path.display()) }
    }

    fn add(&mut self, f: Feature) -> Result<(), Failure> {
        self.features += 1;
        if !self.sink.stream {
            self.doc.add(f);
            return Ok(());
        }
        match &mut self.pending {
            Some(p) if p.id == f.id => cityjson::join(p, f),
            _ => {
                if let Some(p) = self.pending.replace(f) {
                    self.write_line(&p)?;
                }
            }
        }
        Ok(())
    }

    fn write_line(&mut self, f: &Feature) -> Result<(), Failure> {
        if self.stream.is_none() {
            let file = std::fs::File::create(self.tmp()).map_err(|e| self.fail(e))?;
            let mut w = std::io::BufWriter::new(file);
            w.write_all(&self.doc.seq_header()).map_err(|e| self.fail(e))?;
            self.stream = Some(w);
        }
        let line = cityjson::feature_line(f);
        match &mut self.stream {
            Some(w) => w.write_all(&line).map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{e}") }),
            None => Ok(()),
        }
    }

    fn finish(mut self) -> Result<(), Failure> {
        if self.skipped || self.features == 0 {
            if self.stream.take().is_some() {
                let _ = std::fs::remove_file(self.tmp());
            }
            return Ok(());
        }
        if !self.sink.stream {
            let bytes = self.doc.to_bytes();
            return proxybuild::io::write_atomic(&self.sink.path, &bytes).map_err(|e| self.fail(e));
        }
        if let Some(p) = self.pending.take() {
            self.write_line(&p)?;
        }
        if let Some(mut w) = self.stream.take() {
            w.flush().map_err(|e| self.fail(e))?;
            w.into_inner().map_err(|e| self.fail(e.into_error()))?.sync_all().map_err(|e| self.fail(e))?;
        }
        std::fs::rename(self.tmp(), &self.sink.path).map_err(|e| self.fail(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_names_are_safe_and_unique() {
        let mut used = HashSet::new();
        assert_eq!(unique_name("NL.IMBAG.Pand.0503100000028341-0", &mut used), "NL.IMBAG.Pand.0503100000028341-0");
        assert_eq!(unique_name("../../etc/passwd", &mut used), "_.._.._etc_passwd");
        assert_eq!(unique_name("a/b", &mut used), "a_b");
        assert_eq!(unique_name("a:b", &mut used), "a_b-2");
        assert_eq!(unique_name("", &mut used), "_");
        assert_eq!(unique_name("tile.city.json", &mut used), "tile.city.json");
        assert_eq!(unique_name("tile.city.jsonl", &mut used), "tile.city.jsonl");
        assert_eq!(unique_name("tile.city.json", &mut used), "tile-2.city.json");
    }

    #[test]
    fn a_template_keeps_its_lines_and_loses_its_shell() {
        let t = "shell \"x.obj\"\nobject \"b\"\nstyle \"gothic\" # c\noutput \"o.glb\"\nseed 3\n";
        let body = template_body(t);
        assert_eq!(body.lines().count(), 5);
        assert!(body.lines().nth(2).unwrap().starts_with("style \"gothic\""));
        assert!(!body.contains("x.obj") && !body.contains("o.glb") && !body.contains("object"));
        assert!(body.contains("seed 3"));
    }
}

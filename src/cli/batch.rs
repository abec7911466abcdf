//! `proxybuild batch`: every building of cities (CityJSON, CityJSONSeq streams, CityGML, any
//! shell file, folders of them) built with one style or a template recipe: one GLB per building
//! and a report line each, the stages those of `build` (the engine), on `--jobs` threads.
//!
//! Reading is one thread, in input order, handing built shells to the workers through a bounded
//! channel, so the memory is that of the buildings in flight (a CityJSONSeq stream is read one
//! feature at a time; other formats a file at a time). The report is written in input order,
//! whatever the thread count, and every output goes to a temporary file renamed into place, so a
//! file that exists is complete (what `--resume` relies on).

use std::collections::{BTreeMap, HashSet};
use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use clap::Args;
use serde::Serialize;

use super::{Failure, ModelArgs, print_out};
use proxybuild::attrs::style_by::StyleRules;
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
    #[command(flatten)]
    pub model: ModelArgs,
    /// The summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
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
    pub slots: usize,
    pub placed: usize,
    pub fallback: usize,
    pub infeasible: usize,
    pub ncr: f64,
    pub ms: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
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
}

pub fn run(a: BatchArgs) -> Result<(), Failure> {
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
    let settings =
        proxybuild::engine::Settings { allow_outside_shells: true, workspace: Some(out.clone()), ..Default::default() };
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
            let resume = a.resume;
            scope.spawn(move || {
                loop {
                    let next = rx.lock().ok().and_then(|r| r.recv().ok());
                    let Some(w) = next else { break };
                    let seq = w.seq;
                    let line = build_one(&mut engine, w, template, rules, out, resume);
                    if tx.send((seq, line)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(done_tx);
        let writer = scope.spawn(|| write_report(&report_path, done_rx));
        read_inputs(&inputs, &opts, work_tx);
        writer.join().map_err(|_| Failure { code: 1, error: anyhow::anyhow!("the report writer stopped") })?
    })?;
    let secs = start.elapsed().as_secs_f64();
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

#[derive(Default)]
struct Summary {
    total: usize,
    ok: usize,
    failed: usize,
    skipped: usize,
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
    let n = f.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    [".city.json", ".city.jsonl", ".jsonl", ".gml", ".xml", ".obj", ".glb", ".gltf"].iter().any(|e| n.ends_with(e))
}

fn is_stream(f: &Path) -> bool {
    let n = f.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    f.as_os_str() == "-" || n.ends_with(".jsonl") || n.ends_with(".cjseq")
}

/// A building as read: its id, its shell (or why not), its attributes.
type Built = (String, Result<Shell, String>, serde_json::Map<String, serde_json::Value>);

/// Reads every input in order and hands its buildings to the workers; a file or feature that
/// cannot be read becomes a failed building.
fn read_inputs(inputs: &[PathBuf], opts: &LoadOptions, tx: mpsc::SyncSender<Work>) {
    let mut seq = 0usize;
    let mut names = HashSet::new();
    let mut send = |input: &Path, (id, shell, attributes): Built| {
        let name = unique_name(&id, &mut names);
        let w = Work { seq, input: input.to_path_buf(), id, name, shell, attributes };
        seq += 1;
        tx.send(w).is_ok()
    };
    let build = |mut raw: shell::RawShell, input: &Path| -> Built {
        let id = raw.object.clone().unwrap_or_else(|| "building".into());
        let attributes = std::mem::take(&mut raw.attributes);
        let s = shell::topology::build_shell(raw, opts.weld_relative).map_err(|k| {
            proxybuild::LoadError::new(input, Some(proxybuild::error::Location::Object(id.clone())), k).to_string()
        });
        (id, s, attributes)
    };
    let unread = |id: String, e: String| -> Built { (id, Err(e), Default::default()) };
    for input in inputs {
        if is_stream(input) {
            let reader: Box<dyn BufRead> = if input.as_os_str() == "-" {
                Box::new(std::io::BufReader::new(std::io::stdin()))
            } else {
                match std::fs::File::open(input) {
                    Ok(f) => Box::new(std::io::BufReader::with_capacity(1 << 16, f)),
                    Err(e) => {
                        send(input, unread(input.display().to_string(), format!("{}: {e}", input.display())));
                        continue;
                    }
                }
            };
            let mut r = match shell::cityjson::SeqReader::new(input, reader, opts) {
                Ok(r) => r,
                Err(e) => {
                    send(input, unread(input.display().to_string(), e.to_string()));
                    continue;
                }
            };
            while let Some((line, feature)) = r.next_feature() {
                match feature {
                    Ok(raws) => {
                        for raw in raws {
                            if !send(input, build(raw, input)) {
                                return;
                            }
                        }
                    }
                    Err(e) => {
                        if !send(input, unread(format!("{}:{line}", input.display()), e.to_string())) {
                            return;
                        }
                    }
                }
            }
            continue;
        }
        match shell::read_raw(input, opts) {
            Ok(raws) => {
                for raw in raws {
                    if !send(input, build(raw, input)) {
                        return;
                    }
                }
            }
            Err(e) => {
                if !send(input, unread(input.display().to_string(), e.to_string())) {
                    return;
                }
            }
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
    let mut name = base.clone();
    let mut k = 2;
    while !used.insert(name.clone()) {
        name = format!("{base}-{k}");
        k += 1;
    }
    name
}

/// One building through the engine: the recipe is the template with the building's shell,
/// object and output; the GLB written atomically.
fn build_one(
    engine: &mut proxybuild::engine::Engine,
    w: Work,
    template: &str,
    rules: Option<&StyleRules>,
    out: &Path,
    resume: bool,
) -> ReportLine {
    let t = Instant::now();
    let glb = out.join(format!("{}.glb", w.name));
    let mut line = ReportLine {
        id: w.id.clone(),
        input: w.input.display().to_string(),
        output: Some(glb.display().to_string()),
        ..Default::default()
    };
    let failed = |mut line: ReportLine, e: String| {
        line.state = "failed";
        line.output = None;
        line.error = Some(e);
        line.ms = ms(t);
        line
    };
    if resume && glb.is_file() {
        line.state = "skipped";
        return line;
    }
    let shell = match w.shell {
        Ok(s) => s,
        Err(e) => return failed(line, e),
    };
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
    let errors: Vec<String> = o
        .diagnostics
        .iter()
        .filter(|d| d.severity == proxybuild::recipe::check::Severity::Error)
        .map(|d| format!("{}: {}", d.code, d.message))
        .collect();
    let Some(b) = o.building.clone().filter(|_| errors.is_empty()) else {
        return failed(line, if errors.is_empty() { "nothing was built".into() } else { errors.join("; ") });
    };
    let mut o = o;
    o.output = Some(glb.clone());
    if let Err(e) = proxybuild::engine::write_output(&o) {
        return failed(line, format!("{}: {e}", glb.display()));
    }
    let counts = proxybuild::instantiate::summary(&b);
    line.state = "ok";
    line.slots = b.slots.len();
    line.placed = counts.get("placed").copied().unwrap_or(0);
    line.fallback = counts.get("fallback").copied().unwrap_or(0);
    line.infeasible = counts.get("infeasible").copied().unwrap_or(0);
    line.ncr = proxybuild::geom::round6(b.ncr);
    line.ms = ms(t);
    line
}

fn ms(t: Instant) -> f64 {
    (t.elapsed().as_secs_f64() * 1e4).round() / 10.0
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
    for (seq, line) in rx {
        pending.insert(seq, line);
        while let Some(line) = pending.remove(&next) {
            next += 1;
            s.total += 1;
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
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    f.flush().map_err(fail)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(fail)?;
    Ok(s)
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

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

mod input;
mod pool;
mod report;

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::Args;
use serde::Serialize;

use super::{Failure, ModelArgs, print_out};
use proxybuild::attrs::style_by::StyleRules;
use proxybuild::instantiate::cityjson::{self, Feature, Frame};
use proxybuild::shell::{LoadOptions, Shell};

use report::Previous;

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
    /// Skip buildings whose output exists (outputs are renamed into place when complete); the
    /// buildings that failed or timed out in the last run keep their report lines, unless
    /// `--retry-failed`.
    #[arg(long)]
    pub resume: bool,
    /// With `--resume`: build the buildings that failed or timed out in the last run again.
    #[arg(long, requires = "resume")]
    pub retry_failed: bool,
    /// A building still building after this many seconds is reported `timed_out` and the batch
    /// goes on without it (0: no limit).
    #[arg(long, default_value_t = 120.0, value_parser = parse_timeout)]
    pub building_timeout: f64,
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
    /// `ok`, `failed` (with its `error`), `timed_out` (past `--building-timeout`) or `skipped`
    /// (`--resume`, the output exists).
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
    /// With `--resume`: the last run's line of a building that failed there, written as it was.
    #[serde(skip)]
    pub carried: Option<String>,
}

impl ReportLine {
    /// The line of a building that failed before its engine could say more.
    fn failed(id: String, input: String, error: String, ms: f64) -> ReportLine {
        ReportLine {
            id,
            input,
            state: "failed",
            error: Some(error),
            ms: (ms * 10.0).round() / 10.0,
            ..Default::default()
        }
    }
}

fn parse_timeout(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("'{s}': a number of seconds, 0 for no limit")),
    }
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
        "{}: {} buildings: {} ok, {} failed, {} timed out, {} skipped in {:.1} s ({:.1} buildings/s); report {}\n",
        out.display(),
        summary.total,
        summary.ok,
        summary.failed,
        summary.timed_out,
        summary.skipped,
        secs,
        summary.total as f64 / secs.max(1e-9),
        report_path.display()
    );
    if a.json {
        let v = serde_json::json!({
            "out": out.display().to_string(), "report": report_path.display().to_string(),
            "buildings": summary.total, "ok": summary.ok, "failed": summary.failed,
            "timed_out": summary.timed_out, "skipped": summary.skipped,
            "seconds": (secs * 1000.0).round() / 1000.0,
        });
        print_out(&(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"))?;
    } else {
        print_out(&text)?;
    }
    let bad = summary.failed + summary.timed_out;
    if bad > 0 {
        return Err(Failure {
            code: 1,
            error: anyhow::anyhow!(
                "{bad} of {} buildings failed or timed out (see {})",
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
    let inputs = input::expand(&a.inputs).map_err(usage)?;
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    // The engines load before any building is read, so a bad model or asset folder stops here.
    let settings = proxybuild::engine::Settings {
        allow_outside_shells: true,
        workspace: Some(out.clone()),
        textures: a.textures,
        detail: Some(a.detail),
        ..Default::default()
    };
    let make_engine = || super::engine(a.assets.as_deref(), a.styles.as_deref(), &a.model, settings.clone());
    let engines = (0..jobs).map(|_| make_engine()).collect::<Result<Vec<_>, _>>()?;
    let start = Instant::now();
    let opts = LoadOptions { lod: a.lod.clone(), ..Default::default() };
    let report_path = out.join("report.jsonl");
    let previous = if a.resume && !a.retry_failed { Previous::read(&report_path) } else { Previous::default() };
    let (work_tx, work_rx) = mpsc::sync_channel::<Work>(2 * jobs);
    let shared = Arc::new(pool::Shared {
        work: Mutex::new(work_rx),
        setup: BuildSetup {
            template,
            rules,
            out: out.clone(),
            outputs: Outputs { glb: a.format.contains(&OutFormat::Glb), resume: a.resume },
        },
        previous: Mutex::new(previous),
    });
    let timeout = (a.building_timeout > 0.0).then(|| Duration::from_secs_f64(a.building_timeout));
    let pool = pool::Pool::start(engines, shared, &make_engine, timeout)?;
    let report = report::ReportWriter::create(&report_path)?;
    let events = pool.events();
    let cityjson = a.format.contains(&OutFormat::Cityjson).then_some(out.as_path());
    let summary = std::thread::scope(|scope| {
        scope.spawn(|| {
            let total = input::read_inputs(&inputs, &opts, work_tx.clone(), cityjson);
            // Said before the channel closes, so no worker ends before the pool knows the work
            // is over.
            let _ = events.send(pool::Event::Read { total });
            drop(work_tx);
        });
        pool.supervise(report)
    })?;
    Ok(Outcome { out, report: report_path, summary, seconds: start.elapsed().as_secs_f64() })
}

/// Counts of a run, and the stage times of the buildings built.
#[derive(Default)]
pub struct Summary {
    pub total: usize,
    pub ok: usize,
    pub failed: usize,
    /// Past `--building-timeout`.
    pub timed_out: usize,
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

/// What a worker writes.
#[derive(Clone, Copy)]
struct Outputs {
    glb: bool,
    resume: bool,
}

/// What every building of a run is built with.
struct BuildSetup {
    /// The template recipe's body (a building's `shell`, `object` and `output` are appended).
    template: String,
    rules: Option<StyleRules>,
    /// The output folder.
    out: PathBuf,
    outputs: Outputs,
}

/// One building through the engine: the recipe is the template with the building's shell,
/// object and output; the GLB written atomically, the CityJSON feature handed to the report
/// writer. With `--resume` a building is skipped when every output it goes to exists (its GLB,
/// whole;
/// its input's CityJSON file, renamed into place only once the input is done).
fn build_one(
    engine: &mut proxybuild::engine::Engine,
    w: Work,
    setup: &BuildSetup,
    previous: &Mutex<Previous>,
) -> ReportLine {
    let BuildSetup { template, rules, out, outputs } = setup;
    let (rules, outputs) = (rules.as_ref(), *outputs);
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
    // Failed or timed out in the last run (and not `--retry-failed`): its line as it was.
    let carried = match outputs.resume {
        true => previous.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take(&line.input, &line.id),
        false => None,
    };
    if let Some(c) = carried {
        let mut line = failed(line, c.error.unwrap_or_default());
        line.state = c.state;
        line.carried = Some(c.raw);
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
    if let Some(fault) = &o.fault {
        let mut line = failed(line, fault.to_string());
        if *fault == proxybuild::fault::Fault::Cancelled {
            line.state = "timed_out";
        }
        return line;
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

#[cfg(test)]
mod tests {
    use super::input::unique_name;
    use super::*;
    use std::collections::HashSet;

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

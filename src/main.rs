//! The `proxybuild` command line. Exit codes: 0 success, 1 the job failed, 2 bad usage or bad input.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use proxybuild::shell::{self, LoadOptions, UpAxis};

#[derive(Parser)]
#[command(name = "proxybuild", version, about = "Text-guided structured 3D buildings from polygon shells")]
struct Cli {
    /// More log output on stderr (-v info, -vv debug); RUST_LOG overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Read a shell file and report its face–edge graph: counts per shell, and with --json every face and edge.
    Inspect(InspectArgs),
    /// Draw a shell to PNG from two views, faces and edges coloured by role (with --labels) or by orientation.
    Render(RenderArgs),
    /// Cut the walls of a real shell into storeys and bays with window and door faces (roofs and ground untouched); write OBJ.
    Partition(PartitionArgs),
    /// Train the face–edge bigraph encoder on a dataset written by `dataset`.
    Train(TrainArgs),
    /// Generate labelled building shells (OBJ + NAME.labels.json per building) and card.json.
    Dataset(DatasetArgs),
    /// Predict the proxy of a shell: a role with its probabilities for every face and edge.
    Predict(PredictArgs),
    /// Score a model (and the geometric rule baseline) on a dataset split or on real shells with semantic surfaces.
    Eval(EvalArgs),
    /// Measure prediction latency and throughput (medians, against the rule baseline in the same run).
    Bench(BenchArgs),
    /// Turn a recipe's style text into θ_r per role and θ_i per active slot (rules by default).
    Attributes(AttributesArgs),
    /// Build a recipe: predict the proxy, retrieve and place every active slot's asset under hard constraints, write a GLB.
    Build(BuildArgs),
    /// Check `.proxy` recipes: compiler-style diagnostics with stable codes (docs/diagnostics.md); exit 1 on errors.
    Check(CheckArgs),
    /// Build recipes, then rebuild each whenever it, its shell, or the asset/style folders change, until interrupted.
    Watch(WatchArgs),
    /// The language server on stdin/stdout: diagnostics, hover, completion, quick fixes, formatting; rebuilds on save.
    Lsp(LspArgs),
}

#[derive(Args)]
struct WatchArgs {
    /// Recipe files.
    #[arg(required = true)]
    recipes: Vec<PathBuf>,
    /// The folder outputs and shells must stay inside (default: each recipe's folder).
    #[arg(long)]
    workspace: Option<PathBuf>,
    /// Read shells from outside the workspace too.
    #[arg(long)]
    allow_outside_shells: bool,
    /// Your own Ollama host for the LLM attribute source (replaces the host of proxybuild.toml).
    #[arg(long)]
    llm_host: Option<String>,
    /// A folder of extra catalog files (watched).
    #[arg(long)]
    assets: Option<PathBuf>,
    /// A folder of extra style files (watched).
    #[arg(long)]
    styles: Option<PathBuf>,
    #[command(flatten)]
    model: ModelArgs,
}

#[derive(Args)]
struct LspArgs {
    /// A folder of extra catalog files (the client's `proxybuild.assets` setting overrides it).
    #[arg(long)]
    assets: Option<PathBuf>,
    /// A folder of extra style files (the client's `proxybuild.styles` setting overrides it).
    #[arg(long)]
    styles: Option<PathBuf>,
    /// Accepted for editors that pass it; stdio is the only transport.
    #[arg(long, hide = true)]
    stdio: bool,
}

#[derive(Args)]
struct AttributesArgs {
    /// The recipe.
    recipe: PathBuf,
    /// Your own Ollama host for the LLM attribute source (replaces the host of proxybuild.toml; may be another machine).
    #[arg(long)]
    llm_host: Option<String>,
    /// A folder of extra style files (`*.toml`, as in rules/styles/); same names replace shipped ones.
    #[arg(long)]
    styles: Option<PathBuf>,
    #[command(flatten)]
    model: ModelArgs,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct BuildArgs {
    /// The recipe.
    recipe: PathBuf,
    /// Output GLB (default: the recipe's `output`, else RECIPE.glb beside it).
    #[arg(short, long)]
    out: Option<PathBuf>,
    /// A folder of extra catalog files (`*.toml` with `[[asset]]` entries, glTF files beside them).
    #[arg(long)]
    assets: Option<PathBuf>,
    /// A folder of extra style files (as in rules/styles/).
    #[arg(long)]
    styles: Option<PathBuf>,
    /// Place the best candidate at full size with no containment, support or collision test (the paper's ablation).
    #[arg(long)]
    no_constraints: bool,
    /// Top-K candidates per slot.
    #[arg(long, default_value_t = 5)]
    top_k: usize,
    /// Score weights ω_text,ω_geom,ω_param.
    #[arg(long, default_value = "1.5,1.2,0.8", value_parser = parse_weights)]
    weights: [f64; 3],
    #[command(flatten)]
    model: ModelArgs,
    /// Your own Ollama host for the LLM attribute source (replaces the host of proxybuild.toml; may be another machine).
    #[arg(long)]
    llm_host: Option<String>,
    /// The report as JSON: slots, diagnostics, NCR, stage times.
    #[arg(long)]
    json: bool,
}

fn parse_weights(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("'{x}': {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [a, b, c] if v.iter().all(|x| x.is_finite() && *x >= 0.0) && a + b + c > 0.0 => Ok([a, b, c]),
        _ => Err("three non-negative numbers, not all zero, e.g. 1.5,1.2,0.8".into()),
    }
}

#[derive(Args)]
struct CheckArgs {
    /// Recipe files.
    #[arg(required = true)]
    recipes: Vec<PathBuf>,
    /// The folder outputs must stay inside (default: the recipe's folder).
    #[arg(long)]
    workspace: Option<PathBuf>,
    /// Diagnostics as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ModelArgs {
    /// Model file (.bpk with its .json beside it); default the shipped assets/model/encoder.bpk.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Compute backend.
    #[arg(long, value_enum, default_value_t = proxybuild::proxy::Backend::Flex)]
    backend: proxybuild::proxy::Backend,
    /// The network's probabilities as they are, without the role table's slope ranges
    /// (rules/roles.toml) ruling roles out.
    #[arg(long)]
    raw: bool,
}

impl ModelArgs {
    fn load(&self, roles: &proxybuild::roles::RoleTable) -> Result<proxybuild::proxy::Model, Failure> {
        let m = match &self.model {
            Some(p) => proxybuild::proxy::Model::load(p, roles, self.backend),
            None => proxybuild::proxy::Model::shipped(roles, self.backend),
        };
        let mut m = m.map_err(|e| Failure { code: 2, error: e.into() })?;
        m.raw = self.raw;
        Ok(m)
    }
}

#[derive(Args)]
struct PredictArgs {
    #[command(flatten)]
    shell: ShellArgs,
    #[command(flatten)]
    model: ModelArgs,
    /// Every face and edge with its role and probabilities, as JSON (docs/predict.md).
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// A dataset folder (with the split inside), or real shell files / folders of them with
    /// semantic surfaces (CityJSON), scored by role group.
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Split of a dataset folder.
    #[arg(long, default_value = "test")]
    split: String,
    #[command(flatten)]
    model: ModelArgs,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct BenchArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Timed repetitions per figure.
    #[arg(long, default_value_t = 50)]
    reps: usize,
    /// Faces of the single benchmark building (the generated building closest to this).
    #[arg(long, default_value_t = 150)]
    faces: usize,
    /// Measure instantiation instead: NCR with and without the hard constraints over generated
    /// buildings, and a build of the building with about `--slots` active slots, end to end.
    #[arg(long)]
    build: bool,
    /// Generated buildings for the NCR figures (with --build).
    #[arg(long, default_value_t = 100)]
    buildings: usize,
    /// Active slots of the timed building (with --build).
    #[arg(long, default_value_t = 150)]
    slots: usize,
    /// Measure the language server instead: didOpen/didSave to publishDiagnostics on a real
    /// `proxybuild lsp` process, full and after one-pin edits.
    #[arg(long)]
    lsp: bool,
    /// Recipes for --lsp (default: examples/timber_house.proxy and examples/round_tower.proxy).
    #[arg(long)]
    recipe: Vec<PathBuf>,
    /// One-pin saves per server (with --lsp).
    #[arg(long, default_value_t = 10)]
    pins: usize,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    shell: ShellArgs,
    /// Role labels (NAME.labels.json, as `dataset` writes them).
    #[arg(long, conflicts_with = "predict")]
    labels: Option<PathBuf>,
    /// Colour by the roles the model predicts (the shipped one, or --model).
    #[arg(long)]
    predict: bool,
    #[command(flatten)]
    model: ModelArgs,
    /// Output PNG.
    #[arg(short, long)]
    out: PathBuf,
    /// Size of each of the two views in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    size: (u32, u32),
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT"))?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| "bad width")?, h.parse().map_err(|_| "bad height")?);
    if (16..=8192).contains(&w) && (16..=8192).contains(&h) { Ok((w, h)) } else { Err("sizes must be 16..8192".into()) }
}

#[derive(Args)]
struct PartitionArgs {
    #[command(flatten)]
    shell: ShellArgs,
    /// Output OBJ (one `o` per shell, in the input's coordinates, Z up).
    #[arg(short, long)]
    out: PathBuf,
    /// Storey height in metres.
    #[arg(long, default_value_t = 3.0)]
    storey: f64,
    /// Target bay width in metres.
    #[arg(long, default_value_t = 3.0)]
    bay: f64,
    /// Print what was done as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct TrainArgs {
    /// Dataset folder (with train/ and val/).
    #[arg(long)]
    data: PathBuf,
    /// Where to write the model (.bpk, with a .json description beside it).
    #[arg(long, default_value = "model/encoder.bpk")]
    out: PathBuf,
    #[arg(long, default_value_t = 30)]
    epochs: usize,
    /// Ablation: no edge stream (edges get no message passing, faces see no edges).
    #[arg(long)]
    no_edge_stream: bool,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 96)]
    hidden: usize,
    /// AdamW learning rate (lower it to fine-tune a resumed model).
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Stop after this many steps (quick runs).
    #[arg(long)]
    max_steps: Option<usize>,
    /// Use at most this many training buildings.
    #[arg(long)]
    limit: Option<usize>,
    /// Continue from a checkpoint (OUT.ckpt.bpk is written after every epoch).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Print the training report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct DatasetArgs {
    /// Number of buildings.
    #[arg(long, default_value_t = 1250)]
    count: usize,
    /// Seed of every random choice: same seed, same bytes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (created; files in it are replaced).
    #[arg(long)]
    out: PathBuf,
    /// Fractions per split.
    #[arg(long, default_value = "train=0.8,val=0.1,test=0.1", value_parser = proxybuild::dataset::Splits::parse)]
    split: proxybuild::dataset::Splits,
}

#[derive(Args)]
struct ShellArgs {
    /// Shell file: Wavefront OBJ, glTF/GLB, CityJSON (.city.json) or CityJSONSeq (.city.jsonl).
    shell: PathBuf,
    /// Only this object (CityJSON object id, OBJ o/g name, glTF node name).
    #[arg(long)]
    object: Option<String>,
    /// CityJSON level of detail (e.g. 2.2); default the highest 3D LoD of each object.
    #[arg(long)]
    lod: Option<String>,
    /// Weld vertices closer than this fraction of the shell's bounding-box diagonal.
    #[arg(long, default_value_t = 1e-4, value_parser = parse_tolerance)]
    weld: f64,
    /// Up axis of OBJ files.
    #[arg(long, value_enum, default_value_t = UpAxis::Z)]
    up: UpAxis,
}

#[derive(Args)]
struct InspectArgs {
    #[command(flatten)]
    shell: ShellArgs,
    /// Machine-readable output (documented in docs/inspect.md).
    #[arg(long)]
    json: bool,
}

fn parse_tolerance(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && (0.0..0.1).contains(&v) { Ok(v) } else { Err(format!("{s} must be in [0, 0.1)")) }
}

impl ShellArgs {
    fn options(&self) -> LoadOptions {
        LoadOptions { object: self.object.clone(), lod: self.lod.clone(), weld_relative: self.weld, up: self.up, ..Default::default() }
    }
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl From<proxybuild::LoadError> for Failure {
    fn from(e: proxybuild::LoadError) -> Self {
        Failure { code: 2, error: e.into() }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .without_time()
        .init();
}

fn run(command: Command) -> Result<(), Failure> {
    match command {
        Command::Inspect(a) => inspect(a),
        Command::Dataset(a) => dataset(a),
        Command::Render(a) => render(a),
        Command::Partition(a) => partition(a),
        Command::Train(a) => train(a),
        Command::Predict(a) => predict(a),
        Command::Eval(a) => eval(a),
        Command::Bench(a) => bench(a),
        Command::Check(a) => check(a),
        Command::Build(a) => build(a),
        Command::Watch(a) => watch(a),
        Command::Lsp(a) => lsp(a),
        Command::Attributes(a) => attributes(a),
    }
}

fn inspect(a: InspectArgs) -> Result<(), Failure> {
    let shells = shell::load(&a.shell.shell, &a.shell.options())?;
    let report = proxybuild::inspect::Report {
        file: a.shell.shell.display().to_string(),
        shells: shells.iter().map(|s| proxybuild::inspect::shell_report(s, a.json)).collect(),
    };
    let text = if a.json {
        serde_json::to_string_pretty(&report).map_err(|e| Failure { code: 1, error: e.into() })? + "\n"
    } else {
        proxybuild::inspect::human(&report)
    };
    print_out(&text)
}

fn train(a: TrainArgs) -> Result<(), Failure> {
    use proxybuild::proxy::{data, train};
    let roles = proxybuild::roles::RoleTable::shipped();
    let bad = |e: data::DataError| Failure { code: 2, error: e.into() };
    let t0 = std::time::Instant::now();
    let mut train_set = data::load_split(&a.data, "train", &roles).map_err(bad)?;
    if let Some(n) = a.limit {
        train_set.truncate(n);
    }
    let val_set = data::load_split(&a.data, "val", &roles).map_err(bad)?;
    tracing::info!("read {} training and {} validation shells in {:.1} s", train_set.len(), val_set.len(), t0.elapsed().as_secs_f64());
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", dir.display()) })?;
    }
    let cfg = train::TrainConfig { epochs: a.epochs, seed: a.seed, hidden: a.hidden, lr: a.lr, edge_stream: !a.no_edge_stream, max_steps: a.max_steps, ..Default::default() };
    let bar = indicatif::ProgressBar::new(0);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  [{elapsed_precise} < {eta_precise}]").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()));
    let (_, report) = train::train(&train_set, &val_set, &roles, cfg, &a.out, a.resume.as_deref(), |step, total, loss, val| {
        bar.set_length(total as u64);
        bar.set_position(step as u64);
        let v = val.map(|v| format!("  val face {:.3} edge {:.3}", v.face_acc, v.edge_acc)).unwrap_or_default();
        bar.set_message(format!("loss {loss:.4}{v}"));
        if !bar.is_hidden() {
            return;
        }
        if step % 50 == 0 || step == total {
            tracing::info!("step {step}/{total} loss {loss:.4}{v}");
        }
    })
    .map_err(|e| Failure { code: 1, error: e.into() })?;
    bar.finish_and_clear();
    if a.json {
        return print_out(&(serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"));
    }
    let mut text = format!("{}: {} steps, median step {:.0} ms, best epoch {} (val score {:.4}), {:.0} s\n", a.out.display(), report.steps, report.median_step_ms, report.best_epoch, report.best_score, t0.elapsed().as_secs_f64());
    for e in &report.history {
        text += &format!("  epoch {:>3}  loss {:.4}  val face acc {:.4}  edge acc {:.4}  score {:.4}  {:.0} s\n", e.epoch, e.mean_loss, e.val_face_acc, e.val_edge_acc, e.val_score, e.seconds);
    }
    print_out(&text)
}

fn predict(a: PredictArgs) -> Result<(), Failure> {
    use proxybuild::proxy::report;
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = a.model.load(&roles)?;
    let shells = shell::load(&a.shell.shell, &a.shell.options())?;
    let graphs: Vec<proxybuild::graph::Graph> = shells.iter().map(proxybuild::graph::build).collect();
    let mut proxies = Vec::with_capacity(shells.len());
    // Batches of 16 shells: one forward pass each.
    for (ss, gs) in shells.chunks(16).zip(graphs.chunks(16)) {
        let refs: Vec<&proxybuild::graph::Graph> = gs.iter().collect();
        for (s, p) in ss.iter().zip(model.predict_many(&refs)) {
            proxies.push(report::shell_proxy(s, &p, &roles));
        }
    }
    if a.json {
        let text = serde_json::to_string_pretty(&serde_json::json!({"file": a.shell.shell.display().to_string(), "shells": proxies})).map_err(|e| Failure { code: 1, error: e.into() })?;
        return print_out(&(text + "\n"));
    }
    print_out(&report::human_summary(&proxies))
}

fn eval(a: EvalArgs) -> Result<(), Failure> {
    use proxybuild::proxy::{baseline, data, eval::Scores, report::Grouped, train::evaluate_model_and_raw};
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = a.model.load(&roles)?;
    // Unless --raw asks for the network alone, the network's own scores (without the role
    // table's slope ranges) are reported beside the model's.
    let with_raw = !model.raw;
    let is_dataset = a.data.len() == 1 && a.data[0].join(&a.split).is_dir();
    if is_dataset {
        let samples = data::load_split(&a.data[0], &a.split, &roles).map_err(|e| Failure { code: 2, error: e.into() })?;
        let (admitted, net) = evaluate_model_and_raw(&model, &samples, &roles);
        let (scores, raw) = if with_raw { (admitted, Some(net)) } else { (net, None) };
        let base = baseline::evaluate(&samples, &roles);
        if a.json {
            let mut v = serde_json::to_value(&scores).unwrap_or_default();
            v["baseline"] = serde_json::to_value(&base).unwrap_or_default();
            if let Some(r) = &raw {
                let mut r = serde_json::to_value(r).unwrap_or_default();
                if let Some(o) = r.as_object_mut() {
                    o.retain(|k, _| k.ends_with("_acc") || k.ends_with("_macro_f1"));
                }
                v["raw"] = r;
            }
            v["split"] = a.split.clone().into();
            v["buildings"] = samples.len().into();
            return print_out(&(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"));
        }
        let line = |name: &str, s: &Scores| {
            format!("{name:<9} face acc {:.4}  macro-F1 {:.4}   edge acc {:.4}  macro-F1 {:.4}\n", s.face_acc, s.face_macro_f1, s.edge_acc, s.edge_macro_f1)
        };
        let mut text = format!("{} / {}: {} buildings, {} faces, {} edges\n", a.data[0].display(), a.split, samples.len(), scores.faces, scores.edges);
        text += &line("model", &scores);
        if let Some(r) = &raw {
            text += &line("raw net", r);
        }
        text += &line("baseline", &base);
        text += "role              precision  recall     F1   (model)   F1 (baseline)  support\n";
        for (name, r) in &scores.per_role {
            let b = base.per_role.get(name).map_or(0.0, |b| b.f1);
            text += &format!("{name:<17} {:>9.4} {:>7.4} {:>7.4}   {:>14.4} {:>8}\n", r.precision, r.recall, r.f1, b, r.support);
        }
        return print_out(&text);
    }
    // Real shells with semantic surfaces: grouped accuracy.
    let mut files = Vec::new();
    for p in &a.data {
        if p.is_dir() {
            let mut inner: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{}: {e}", p.display()) })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.ends_with(".json") || n.ends_with(".jsonl")))
                .collect();
            inner.sort();
            files.extend(inner);
        } else {
            files.push(p.clone());
        }
    }
    let (mut net, mut rules, mut raw) = (Grouped::default(), Grouped::default(), Grouped::default());
    let mut per_file = Vec::new();
    for f in &files {
        let shells = shell::load(f, &LoadOptions::default())?;
        let (mut fnet, mut frules) = (Grouped::default(), Grouped::default());
        for s in &shells {
            let g = proxybuild::graph::build(s);
            // One forward pass: the network's own roles, then the slope ranges applied to them.
            let rp = model.predict_raw(&g);
            let r = rp.face_roles();
            let p = if with_raw { model.admit(rp, &g).face_roles() } else { r.clone() };
            let (b, _) = baseline::predict(s, &g, &roles);
            for (acc, roles_of) in [(&mut net, &p), (&mut fnet, &p), (&mut rules, &b), (&mut frules, &b)] {
                acc.add(s, &g, roles_of, &roles);
            }
            if with_raw {
                raw.add(s, &g, &r, &roles);
            }
        }
        per_file.push(serde_json::json!({"file": f.display().to_string(), "shells": shells.len(), "model": fnet, "baseline": frules}));
    }
    if net.faces == 0 {
        return Err(Failure { code: 2, error: anyhow::anyhow!("no faces with semantic surface types (WallSurface, RoofSurface, GroundSurface) in {}", files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")) });
    }
    if a.json {
        let mut v = serde_json::json!({"grouped_acc": net.accuracy, "faces": net.faces, "model": net, "baseline": rules, "files": per_file});
        if with_raw {
            v["raw"] = serde_json::to_value(&raw).unwrap_or_default();
        }
        return print_out(&(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"));
    }
    let mut text = String::new();
    for pf in &per_file {
        text += &format!("{}: {} shells, model {:.4}, baseline {:.4} ({} faces)\n", pf["file"].as_str().unwrap_or(""), pf["shells"], pf["model"]["accuracy"].as_f64().unwrap_or(0.0), pf["baseline"]["accuracy"].as_f64().unwrap_or(0.0), pf["model"]["faces"]);
    }
    text += &format!("grouped accuracy: model {:.4}, baseline {:.4} over {} faces\n", net.accuracy, rules.accuracy, net.faces);
    if with_raw {
        text += &format!("  the network without the slope ranges (--raw): {:.4}\n", raw.accuracy);
    }
    for (t, g) in &net.per_type {
        let b = rules.per_type.get(t).map_or(0.0, |b| b.accuracy);
        text += &format!("  {t:<14} {:>6} faces  model {:.4}  baseline {:.4}  predicted {:?}\n", g.faces, g.accuracy, b, g.predicted);
    }
    print_out(&text)
}

/// Parse and check one recipe (loading its shell for the slot ids, without the model).
fn check_one(path: &std::path::Path, workspace: Option<&std::path::Path>) -> Result<Vec<proxybuild::spec::check::Diagnostic>, Failure> {
    use proxybuild::spec::{self, check};
    let roles = proxybuild::roles::RoleTable::shipped();
    let params = proxybuild::params::ParamTable::shipped();
    let src = std::fs::read_to_string(path).map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{}: cannot read recipe: {e}", path.display()) })?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    let workspace = workspace.map(|w| w.to_path_buf()).unwrap_or_else(|| dir.to_path_buf());
    let (recipe, parse_errors) = spec::parse(&src);
    let read = |p: &std::path::Path| std::fs::read_to_string(p);
    let allowed = |p: &std::path::Path| check::inside(&proxybuild::daemon::normalize(&workspace), &proxybuild::daemon::normalize(p));
    let expanded = spec::include::expand(recipe, path, &spec::include::Files { read: &read, allowed: &allowed });
    let recipe = expanded.recipe;
    let (header, mut diags) = check::check_recipe(&recipe, &parse_errors, &roles, &params, dir, &workspace);
    diags.extend(expanded.diagnostics);
    if let Some(sh) = &header.shell {
        let opts = LoadOptions { object: header.object.as_ref().map(|o| o.node.clone()), ..Default::default() };
        match shell::load(&dir.join(&sh.node), &opts) {
            Ok(shells) => {
                if shells.len() > 1 && header.object.is_none() {
                    diags.push(check::several_buildings(sh, shells.len(), shells[0].object.as_deref()));
                } else if let Some(s) = shells.first() {
                    diags.extend(check::check_slots(&recipe, s.faces.len(), s.edges.len()));
                }
            }
            Err(e) => diags.push(check::shell_error(&e, &header)),
        }
    }
    diags.sort_by_key(|d| (d.span.line, d.span.col));
    Ok(diags)
}

fn attributes(a: AttributesArgs) -> Result<(), Failure> {
    let name = a.recipe.display().to_string();
    let settings = proxybuild::engine::Settings { allow_outside_shells: true, llm_host: a.llm_host.clone(), ..Default::default() };
    let mut engine = engine(None, a.styles.as_deref(), &a.model, settings)?;
    let text = std::fs::read_to_string(&a.recipe).map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{name}: cannot read recipe: {e}") })?;
    let o = engine.compute(&a.recipe, &text);
    for d in o.diagnostics.iter().filter(|d| d.severity != proxybuild::spec::check::Severity::Error && d.slots.is_empty()) {
        eprintln!("{}", d.render(&name));
    }
    let Some(out) = o.attrs.as_ref() else {
        let errors: Vec<String> = o.diagnostics.iter().filter(|d| d.severity == proxybuild::spec::check::Severity::Error).map(|d| d.render(&name)).collect();
        return Err(Failure { code: 1, error: anyhow::anyhow!("{}", errors.join("\n")) });
    };
    if a.json {
        return print_out(&(serde_json::to_string_pretty(&out).unwrap_or_default() + "\n"));
    }
    let mut text = format!("style \"{}\"\n", out.style_text);
    for (role, ra) in &out.theta_r {
        let n = out.slots.iter().filter(|s| &s.role == role).count();
        let ps: Vec<String> = ra.procedural_params_theta_r.iter().map(|(k, v)| format!("{k}={}", serde_json::to_string(v).unwrap_or_default())).collect();
        text += &format!("{role:<15} {:<24} {:>4} slot(s){}  {}  [{}]\n", ra.style, n, if ra.active { "" } else { " (off)" }, ra.semantic_attributes.family, ps.join(", "));
    }
    print_out(&text)
}

/// The engine for `build` and `watch`: the shipped tables, the library with a user's assets, the
/// style rules with a user's styles, the model.
fn engine(assets: Option<&std::path::Path>, styles: Option<&std::path::Path>, model: &ModelArgs, settings: proxybuild::engine::Settings) -> Result<proxybuild::engine::Engine, Failure> {
    let roles = proxybuild::roles::RoleTable::shipped();
    let params = proxybuild::params::ParamTable::shipped();
    let lib = load_library(&roles, &params, assets)?;
    let book = load_book(&params, styles)?;
    let model = model.load(&roles)?;
    Ok(proxybuild::engine::Engine::new(roles, params, lib, book, model, settings))
}

fn load_library(roles: &proxybuild::roles::RoleTable, params: &proxybuild::params::ParamTable, assets: Option<&std::path::Path>) -> Result<proxybuild::library::Library, Failure> {
    let user = match assets {
        Some(d) => proxybuild::library::load_dir(d).map_err(|e| Failure { code: 2, error: e.into() })?,
        None => Vec::new(),
    };
    proxybuild::library::Library::from_files(roles, params, user).map_err(|e| Failure { code: 2, error: e.into() })
}

fn load_book(params: &proxybuild::params::ParamTable, styles: Option<&std::path::Path>) -> Result<proxybuild::attrs::rules::RuleBook, Failure> {
    match styles {
        Some(d) => proxybuild::attrs::rules::RuleBook::with_dir(d, params),
        None => proxybuild::attrs::rules::RuleBook::shipped(params),
    }
    .map_err(|e| Failure { code: 2, error: e.into() })
}

fn build_options(no_constraints: bool, top_k: usize, [w1, w2, w3]: [f64; 3]) -> proxybuild::build::Options {
    proxybuild::build::Options { constraints: !no_constraints, top_k: top_k.max(1), weights: proxybuild::build::score::Weights { text: w1, geom: w2, param: w3, ..Default::default() } }
}

fn build(a: BuildArgs) -> Result<(), Failure> {
    let start = std::time::Instant::now();
    let name = a.recipe.display().to_string();
    // The user named this recipe on the command line: its shell may live anywhere; outputs stay
    // inside the recipe's folder.
    let settings = proxybuild::engine::Settings { allow_outside_shells: true, build: build_options(a.no_constraints, a.top_k, a.weights), llm_host: a.llm_host.clone(), ..Default::default() };
    let mut engine = engine(a.assets.as_deref(), a.styles.as_deref(), &a.model, settings)?;
    let text = std::fs::read_to_string(&a.recipe).map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{name}: cannot read recipe: {e}") })?;
    let mut o = engine.compute(&a.recipe, &text);
    if let Some(out) = &a.out {
        o.output = Some(out.clone());
    }
    let recipe_diags: Vec<&proxybuild::engine::Diag> = o.diagnostics.iter().filter(|d| d.slots.is_empty()).collect();
    for d in recipe_diags.iter().filter(|d| d.severity != proxybuild::spec::check::Severity::Error) {
        eprintln!("{}", d.render(&name));
    }
    let Some(b) = o.building.clone() else {
        let errors: Vec<String> = recipe_diags.iter().filter(|d| d.severity == proxybuild::spec::check::Severity::Error).map(|d| d.render(&name)).collect();
        return Err(Failure { code: 1, error: anyhow::anyhow!("{}", errors.join("\n")) });
    };
    let t = std::time::Instant::now();
    let out = proxybuild::engine::write_output(&o).map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", o.output.as_ref().map(|p| p.display().to_string()).unwrap_or_default()) })?.unwrap_or_default();
    let mut timings = b.timings_ms.clone();
    for (k, v) in o.timings_ms.iter().filter(|(k, _)| !["build", "total", "shell"].contains(&k.as_str())) {
        timings.insert(k.clone(), *v);
    }
    timings.insert("write".into(), t.elapsed().as_secs_f64() * 1e3);
    timings.insert("total".into(), start.elapsed().as_secs_f64() * 1e3);
    let timings: std::collections::BTreeMap<&String, f64> = timings.iter().map(|(k, v)| (k, (v * 1000.0).round() / 1000.0)).collect();
    let bytes = o.glb.as_ref().map_or(0, Vec::len);
    if a.json {
        let report = serde_json::json!({
            "output": out.display().to_string(),
            "slots": b.slots,
            "diagnostics": b.diagnostics,
            "ncr": proxybuild::geom::round6(b.ncr),
            "colliding": b.colliding,
            "components": b.components.len(),
            "triangles": b.triangle_count(),
            "bytes": bytes,
            "timings_ms": timings,
        });
        return print_out(&(serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"));
    }
    let counts = proxybuild::build::summary(&b);
    let mut text = String::new();
    for d in o.diagnostics.iter().filter(|d| !d.slots.is_empty()) {
        text += &d.render(&name);
        text.push('\n');
    }
    text += &format!(
        "{}: {} slots ({} placed, {} fallback, {} infeasible), {} components, {} triangles, NCR {:.1}%, {:.0} ms\n",
        out.display(),
        b.slots.len(),
        counts.get("placed").unwrap_or(&0),
        counts.get("fallback").unwrap_or(&0),
        counts.get("infeasible").unwrap_or(&0),
        b.components.len(),
        b.triangle_count(),
        b.ncr * 100.0,
        start.elapsed().as_secs_f64() * 1e3
    );
    print_out(&text)
}

fn watch(a: WatchArgs) -> Result<(), Failure> {
    let sources = proxybuild::daemon::watch::Sources { assets: a.assets.clone(), styles: a.styles.clone() };
    let settings = proxybuild::engine::Settings { workspace: a.workspace.clone(), allow_outside_shells: a.allow_outside_shells, llm_host: a.llm_host.clone(), ..Default::default() };
    let mut engine = engine(a.assets.as_deref(), a.styles.as_deref(), &a.model, settings)?;
    let stop = std::sync::atomic::AtomicBool::new(false);
    proxybuild::daemon::watch::run(&mut engine, &a.recipes, &sources, &mut std::io::stdout(), &stop).map_err(|e| Failure { code: 1, error: anyhow::anyhow!(e) })
}

fn lsp(a: LspArgs) -> Result<(), Failure> {
    let opts = proxybuild::lsp::Options { sources: proxybuild::daemon::watch::Sources { assets: a.assets, styles: a.styles }, build: Default::default() };
    proxybuild::lsp::serve_stdio(opts).map_err(|e| Failure { code: 1, error: e.into() })
}

fn check(a: CheckArgs) -> Result<(), Failure> {
    let (mut text, mut all, mut errors) = (String::new(), Vec::new(), 0);
    for path in &a.recipes {
        let diagnostics = check_one(path, a.workspace.as_deref())?;
        let name = path.display().to_string();
        for d in &diagnostics {
            errors += usize::from(d.severity == proxybuild::spec::check::Severity::Error);
            text += &d.render(&name);
            text.push('\n');
        }
        all.push(serde_json::json!({"file": name, "diagnostics": diagnostics}));
    }
    let out = if a.json { serde_json::to_string_pretty(&all).unwrap_or_default() + "\n" } else { text };
    print_out(&out)?;
    if errors > 0 {
        return Err(Failure { code: 1, error: anyhow::anyhow!("{errors} error(s) in {} recipe(s)", a.recipes.len()) });
    }
    Ok(())
}

fn bench(a: BenchArgs) -> Result<(), Failure> {
    if a.lsp {
        let exe = std::env::current_exe().map_err(|e| Failure { code: 1, error: e.into() })?;
        let recipes = if a.recipe.is_empty() { vec![PathBuf::from("examples/timber_house.proxy"), PathBuf::from("examples/round_tower.proxy")] } else { a.recipe.clone() };
        let r = proxybuild::lsp::bench::run(&exe, &recipes, a.reps.clamp(1, 50), a.pins.max(1)).map_err(|e| Failure { code: 1, error: anyhow::anyhow!(e) })?;
        if a.json {
            return print_out(&(serde_json::to_string_pretty(&r).unwrap_or_default() + "\n"));
        }
        return print_out(&r.human());
    }
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = a.model.load(&roles)?;
    if a.build {
        let params = proxybuild::params::ParamTable::shipped();
        let lib = proxybuild::library::Library::shipped(&roles, &params).map_err(|e| Failure { code: 2, error: e.into() })?;
        let book = proxybuild::attrs::rules::RuleBook::shipped(&params).map_err(|e| Failure { code: 2, error: e.into() })?;
        let r = proxybuild::build::bench::run(&model, &roles, &params, &lib, &book, a.buildings, a.slots, a.reps.max(3));
        if a.json {
            return print_out(&(serde_json::to_string_pretty(&r).unwrap_or_default() + "\n"));
        }
        return print_out(&r.human());
    }
    let report = proxybuild::proxy::bench::run(&model, &roles, a.faces, a.reps.max(3));
    if a.json {
        return print_out(&(serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"));
    }
    print_out(&report.human())
}

fn partition(a: PartitionArgs) -> Result<(), Failure> {
    use proxybuild::dataset::partition::{partition_shell, PartitionOptions};
    if !(a.storey >= 2.0 && a.storey <= 10.0 && a.bay >= 1.0 && a.bay <= 20.0) {
        return Err(Failure { code: 2, error: anyhow::anyhow!("--storey must be in [2, 10] m and --bay in [1, 20] m") });
    }
    let shells = shell::load(&a.shell.shell, &a.shell.options())?;
    let opts = PartitionOptions { storey: a.storey, bay: a.bay, ..Default::default() };
    let mut obj = format!("# proxybuild partition of {}: Z up, metres, input coordinates\n", a.shell.shell.display());
    let mut offset = 0;
    let mut reports = Vec::new();
    for (k, s) in shells.iter().enumerate() {
        let name = s.object.clone().unwrap_or_else(|| format!("shell{k}"));
        let (out, rep) = partition_shell(s, &name, opts, s.origin);
        out.obj_block(&mut obj, offset);
        offset += out.points.len();
        reports.push(serde_json::json!({"object": name, "report": rep}));
    }
    proxybuild::io::write_atomic(&a.out, obj.as_bytes()).map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", a.out.display()) })?;
    if a.json {
        let text = serde_json::to_string_pretty(&serde_json::json!({"out": a.out.display().to_string(), "shells": reports})).unwrap_or_default();
        return print_out(&(text + "\n"));
    }
    let (mut cut, mut windows, mut doors) = (0, 0, 0);
    for r in &reports {
        cut += r["report"]["walls_cut"].as_u64().unwrap_or(0);
        windows += r["report"]["windows"].as_u64().unwrap_or(0);
        doors += r["report"]["doors"].as_u64().unwrap_or(0);
    }
    print_out(&format!("{}: {} shell(s), {cut} walls cut, {windows} windows, {doors} doors\n", a.out.display(), reports.len()))
}

fn render(a: RenderArgs) -> Result<(), Failure> {
    let bad = |msg: String| Failure { code: 2, error: anyhow::anyhow!(msg) };
    // A built building (a glTF with materials) is drawn in its materials, from three views.
    let ext = a.shell.shell.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    if a.labels.is_none() && !a.predict && (ext == "glb" || ext == "gltf") {
        let (doc, buffers, _) = gltf::import(&a.shell.shell).map_err(|e| bad(format!("{}: cannot read glTF: {e}", a.shell.shell.display())))?;
        if let Some(scene) = proxybuild::render::gltf_scene(&doc, &buffers) {
            let img = proxybuild::render::render(&scene, a.size.0, a.size.1, &[(-60.0, 25.0), (120.0, 25.0), (20.0, 55.0)]);
            return write_png(&img, &a.out);
        }
    }
    let shells = shell::load(&a.shell.shell, &a.shell.options())?;
    let labels = match &a.labels {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| bad(format!("{}: cannot read file: {e}", p.display())))?;
            let l: proxybuild::dataset::labelled::LabelsIn =
                serde_json::from_str(&text).map_err(|e| bad(format!("{}:{}: malformed labels: {e}", p.display(), e.line())))?;
            Some((p, l))
        }
        None => None,
    };
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = if a.predict { Some(a.model.load(&roles)?) } else { None };
    let mut scene = proxybuild::render::Scene::default();
    for s in &shells {
        let (faces, edges) = match (&labels, &model) {
            (Some((p, l)), _) => {
                let (f, e) = l.for_shell(s).map_err(|m| bad(format!("{}: {m}", p.display())))?;
                (Some(f), Some(e))
            }
            (None, Some(m)) => {
                let p = m.predict(&proxybuild::graph::build(s));
                let f = p.face_roles().into_iter().map(|r| roles.face[r].name.clone()).collect::<Vec<_>>();
                let e = p.edge_roles().into_iter().map(|r| roles.edge[r].name.clone()).collect::<Vec<_>>();
                (Some(f), Some(e))
            }
            (None, None) => (None, None),
        };
        let part = proxybuild::render::shell_scene(s, faces.as_deref(), edges.as_deref());
        // Shells of one file are drawn where they stand relative to each other.
        let shift = s.origin - shells[0].origin;
        scene.triangles.extend(part.triangles.into_iter().map(|(t, c)| (t.map(|p| p + shift), c)));
        scene.lines.extend(part.lines.into_iter().map(|(x, y, c, w)| (x + shift, y + shift, c, w)));
    }
    let img = proxybuild::render::render(&scene, a.size.0, a.size.1, &[(-60.0, 28.0), (120.0, 28.0)]);
    write_png(&img, &a.out)
}

fn write_png(img: &image::RgbImage, out: &std::path::Path) -> Result<(), Failure> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(|e| Failure { code: 1, error: e.into() })?;
    proxybuild::io::write_atomic(out, &png).map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", out.display()) })?;
    print_out(&format!("{}\n", out.display()))
}

fn dataset(a: DatasetArgs) -> Result<(), Failure> {
    let start = std::time::Instant::now();
    let bar = indicatif::ProgressBar::new(a.count as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let card = proxybuild::dataset::write_dataset(&a.out, a.count, a.seed, a.split, |i| bar.set_position(i as u64))
        .map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", a.out.display()) })?;
    bar.finish_and_clear();
    let mut text = format!("{}: {} buildings in {:.1} s\n", a.out.display(), card.count, start.elapsed().as_secs_f64());
    for (name, s) in &card.per_split {
        text += &format!("  {name:<5} {:>5} buildings  {:>8} face slots  {:>8} edge slots\n", s.buildings, s.face_slots, s.edge_slots);
    }
    print_out(&text)
}

/// Write to stdout; a closed pipe (e.g. `| head`) is not an error.
fn print_out(text: &str) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Failure { code: 1, error: e.into() }),
    }
}

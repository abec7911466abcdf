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
    /// Generate labelled building shells (OBJ + NAME.labels.json per building) and card.json.
    Dataset(DatasetArgs),
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    shell: ShellArgs,
    /// Role labels (NAME.labels.json, as `dataset` writes them).
    #[arg(long)]
    labels: Option<PathBuf>,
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
    let shells = shell::load(&a.shell.shell, &a.shell.options())?;
    let bad = |msg: String| Failure { code: 2, error: anyhow::anyhow!(msg) };
    let labels = match &a.labels {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| bad(format!("{}: cannot read file: {e}", p.display())))?;
            let l: proxybuild::dataset::labelled::LabelsIn =
                serde_json::from_str(&text).map_err(|e| bad(format!("{}:{}: malformed labels: {e}", p.display(), e.line())))?;
            Some((p, l))
        }
        None => None,
    };
    let mut scene = proxybuild::render::Scene::default();
    for s in &shells {
        let (faces, edges) = match &labels {
            Some((p, l)) => {
                let (f, e) = l.for_shell(s).map_err(|m| bad(format!("{}: {m}", p.display())))?;
                (Some(f), Some(e))
            }
            None => (None, None),
        };
        let part = proxybuild::render::shell_scene(s, faces.as_deref(), edges.as_deref());
        // Shells of one file are drawn where they stand relative to each other.
        let shift = s.origin - shells[0].origin;
        scene.triangles.extend(part.triangles.into_iter().map(|(t, c)| (t.map(|p| p + shift), c)));
        scene.lines.extend(part.lines.into_iter().map(|(x, y, c, w)| (x + shift, y + shift, c, w)));
    }
    let img = proxybuild::render::render(&scene, a.size.0, a.size.1, &[(-60.0, 28.0), (120.0, 28.0)]);
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(|e| Failure { code: 1, error: e.into() })?;
    proxybuild::io::write_atomic(&a.out, &png).map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", a.out.display()) })?;
    print_out(&format!("{}\n", a.out.display()))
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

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
    /// Generate labelled building shells (OBJ + NAME.labels.json per building) and card.json.
    Dataset(DatasetArgs),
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

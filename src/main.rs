//! The `proxybuild` command line: parses the arguments, sets up logging on stderr and dispatches to
//! the command's module in `cli/`. Exit codes: 0 success, 1 the job failed, 2 bad usage or bad
//! input.

mod cli;

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use cli::Failure;

/// mimalloc rather than the system's allocator: see Cargo.toml.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
    Inspect(cli::inspect::InspectArgs),
    /// Draw a shell to PNG from two views, faces and edges coloured by role (with --labels) or by orientation.
    Render(cli::render::RenderArgs),
    /// Cut the walls of a real shell into storeys and bays with window and door faces (roofs and ground untouched); write OBJ.
    Partition(cli::partition::PartitionArgs),
    /// Train the face–edge bigraph encoder on a dataset written by `dataset`.
    Train(cli::train::TrainArgs),
    /// Generate labelled building shells (OBJ + NAME.labels.json per building) and card.json.
    Dataset(cli::dataset::DatasetArgs),
    /// Predict the proxy of a shell: a role with its probabilities for every face and edge.
    Predict(cli::predict::PredictArgs),
    /// Score a model (and the geometric rule baseline) on a dataset split or on real shells with semantic surfaces.
    Eval(cli::eval::EvalArgs),
    /// Measure prediction latency and throughput (medians, against the rule baseline in the same run).
    Bench(cli::bench::BenchArgs),
    /// Turn a recipe's style text into θ_r per role and θ_i per active slot (rules by default).
    Attributes(cli::attributes::AttributesArgs),
    /// Build a recipe: predict the proxy, retrieve and place every active slot's asset under hard constraints, write a GLB.
    Build(cli::build::BuildArgs),
    /// Build every building of cities (CityJSON, CityJSONSeq streams, CityGML, folders) with one style or a template recipe: a GLB each and DIR/report.jsonl.
    Batch(cli::batch::BatchArgs),
    /// Check `.proxy` recipes: compiler-style diagnostics with stable codes (docs/diagnostics.md); exit 1 on errors.
    Check(cli::check::CheckArgs),
    /// Build recipes, then rebuild each whenever it, its shell, or the asset/style folders change, until interrupted.
    Watch(cli::watch::WatchArgs),
    /// The language server on stdin/stdout: diagnostics, hover, completion, quick fixes, formatting; rebuilds on save.
    Lsp(cli::lsp::LspArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    if let Some(dir) = maps_cache() {
        proxybuild::instantiate::texture::keep_on_disk(dir);
    }
    // A panic anywhere in a command is our bug: one line that says so, exit 1 (a backtrace only
    // with RUST_BACKTRACE); the engine already turns its own into `internal-error` outcomes.
    let result = proxybuild::fault::catch_mut(|| run(cli.command))
        .unwrap_or_else(|fault| Err(Failure { code: 1, error: fault.into() }));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            match f.error.downcast_ref::<proxybuild::fault::Fault>() {
                Some(fault) => {
                    eprintln!("error[internal-error]: {} ({})", fault.detail(), proxybuild::fault::REPORT_IT)
                }
                None => eprintln!("error: {:#}", f.error),
            }
            ExitCode::from(f.code)
        }
    }
}

/// Where baked texture maps are kept between runs: `PROXYBUILD_CACHE_DIR`, else
/// `$XDG_CACHE_HOME/proxybuild`, else `~/.cache/proxybuild`, under `maps/`. `PROXYBUILD_CACHE_DIR=off`
/// keeps them in memory only.
fn maps_cache() -> Option<std::path::PathBuf> {
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(std::path::PathBuf::from);
    let root = match var("PROXYBUILD_CACHE_DIR") {
        Some(d) if d.as_os_str() == "off" => return None,
        Some(d) => d,
        None => var("XDG_CACHE_HOME").or_else(|| var("HOME").map(|h| h.join(".cache")))?.join("proxybuild"),
    };
    Some(root.join("maps"))
}

fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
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
        Command::Inspect(a) => cli::inspect::run(a),
        Command::Dataset(a) => cli::dataset::run(a),
        Command::Render(a) => cli::render::run(a),
        Command::Partition(a) => cli::partition::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Predict(a) => cli::predict::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Bench(a) => cli::bench::run(a),
        Command::Check(a) => cli::check::run(a),
        Command::Build(a) => cli::build::run(a),
        Command::Batch(a) => cli::batch::run(a),
        Command::Watch(a) => cli::watch::run(a),
        Command::Lsp(a) => cli::lsp::run(a),
        Command::Attributes(a) => cli::attributes::run(a),
    }
}

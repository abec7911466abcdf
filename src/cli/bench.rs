//! `proxybuild bench`: prediction latency and throughput, instantiation (`--build`) or the language server (`--lsp`), medians against a baseline in the same run.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, print_out};

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Timed repetitions per figure.
    #[arg(long, default_value_t = 50)]
    pub reps: usize,
    /// Faces of the single benchmark building (the generated building closest to this).
    #[arg(long, default_value_t = 150)]
    pub faces: usize,
    /// Measure instantiation instead: NCR with and without the hard constraints over generated
    /// buildings, and a build of the building with about `--slots` active slots, end to end.
    #[arg(long)]
    pub build: bool,
    /// Generated buildings for the NCR figures (with --build).
    #[arg(long, default_value_t = 100)]
    pub buildings: usize,
    /// Active slots of the timed building (with --build).
    #[arg(long, default_value_t = 150)]
    pub slots: usize,
    /// Measure the language server instead: didOpen/didSave to publishDiagnostics on a real
    /// `proxybuild lsp` process, full and after one-pin edits.
    #[arg(long)]
    pub lsp: bool,
    /// Recipes for --lsp (default: examples/timber_house.proxy and examples/round_tower.proxy).
    #[arg(long)]
    pub recipe: Vec<PathBuf>,
    /// One-pin saves per server (with --lsp).
    #[arg(long, default_value_t = 10)]
    pub pins: usize,
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: BenchArgs) -> Result<(), Failure> {
    if a.lsp {
        let exe = std::env::current_exe().map_err(|e| Failure { code: 1, error: e.into() })?;
        let recipes = if a.recipe.is_empty() {
            vec![PathBuf::from("examples/timber_house.proxy"), PathBuf::from("examples/round_tower.proxy")]
        } else {
            a.recipe.clone()
        };
        let r = proxybuild::lsp::bench::run(&exe, &recipes, a.reps.clamp(1, 50), a.pins.max(1))
            .map_err(|e| Failure { code: 1, error: anyhow::anyhow!(e) })?;
        if a.json {
            return print_out(&(serde_json::to_string_pretty(&r).unwrap_or_default() + "\n"));
        }
        return print_out(&r.human());
    }
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = a.model.load(&roles)?;
    if a.build {
        let params = proxybuild::params::ParamTable::shipped();
        let lib =
            proxybuild::library::Library::shipped(&roles, &params).map_err(|e| Failure { code: 2, error: e.into() })?;
        let book =
            proxybuild::attrs::rules::RuleBook::shipped(&params).map_err(|e| Failure { code: 2, error: e.into() })?;
        let r = proxybuild::instantiate::bench::run(
            &model,
            &roles,
            &params,
            &lib,
            &book,
            proxybuild::instantiate::bench::Workload {
                buildings: a.buildings,
                target_slots: a.slots,
                reps: a.reps.max(3),
            },
        );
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

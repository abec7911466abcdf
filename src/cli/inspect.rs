//! `proxybuild inspect`: the face–edge graph of a shell: counts per shell, and every face and edge with `--json`.

use clap::Args;

use super::{Failure, ShellArgs, load_shells, print_out};

#[derive(Args)]
pub struct InspectArgs {
    #[command(flatten)]
    pub shell: ShellArgs,
    /// Cut a coarse shell's walls into storeys and bays first, as a recipe's `partition auto`
    /// does (default sizes): the ids shown are then those a recipe's `face N` names.
    #[arg(long)]
    pub partition: bool,
    /// Machine-readable output (documented in docs/inspect.md).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: InspectArgs) -> Result<(), Failure> {
    let shells = load_shells(&a.shell, a.partition)?;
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

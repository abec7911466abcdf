//! `proxybuild predict`: the proxy of a shell: every face's and edge's role with its probabilities.

use clap::Args;

use super::{Failure, ModelArgs, ShellArgs, load_shells, print_out};

#[derive(Args)]
pub struct PredictArgs {
    #[command(flatten)]
    pub shell: ShellArgs,
    /// Cut a coarse shell's walls into storeys and bays first, as a recipe's `partition auto`
    /// does (default sizes): the ids shown are then those a recipe's `face N` names.
    #[arg(long)]
    pub partition: bool,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Every face and edge with its role and probabilities, as JSON (docs/predict.md).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: PredictArgs) -> Result<(), Failure> {
    use proxybuild::proxy::report;
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = a.model.load(&roles)?;
    let shells = load_shells(&a.shell, a.partition)?;
    let graphs: Vec<proxybuild::graph::Graph> = shells.iter().map(proxybuild::graph::build).collect();
    // Batches of 16 shells, one forward pass each; a large shell in segments.
    let pairs: Vec<_> = shells.iter().zip(&graphs).collect();
    let proxies: Vec<_> =
        pairs.iter().zip(model.predict_shells(&pairs)).map(|((s, _), p)| report::shell_proxy(s, &p, &roles)).collect();
    if a.json {
        let text = serde_json::to_string_pretty(
            &serde_json::json!({"file": a.shell.shell.display().to_string(), "shells": proxies}),
        )
        .map_err(|e| Failure { code: 1, error: e.into() })?;
        return print_out(&(text + "\n"));
    }
    print_out(&report::human_summary(&proxies))
}

//! `proxybuild watch`: builds recipes and rebuilds each whenever it, its shell or the asset and style folders change.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, engine};

#[derive(Args)]
pub struct WatchArgs {
    /// Recipe files.
    #[arg(required = true)]
    pub recipes: Vec<PathBuf>,
    /// The folder outputs and shells must stay inside (default: each recipe's folder).
    #[arg(long)]
    pub workspace: Option<PathBuf>,
    /// Read shells from outside the workspace too.
    #[arg(long)]
    pub allow_outside_shells: bool,
    /// Your own Ollama host for the LLM attribute source (replaces the host of proxybuild.toml).
    #[arg(long)]
    pub llm_host: Option<String>,
    /// A folder of extra catalog files (watched).
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// A folder of extra style files (watched).
    #[arg(long)]
    pub styles: Option<PathBuf>,
    #[command(flatten)]
    pub model: ModelArgs,
}

pub fn run(a: WatchArgs) -> Result<(), Failure> {
    let sources = proxybuild::daemon::watch::Sources { assets: a.assets.clone(), styles: a.styles.clone() };
    let settings = proxybuild::engine::Settings {
        workspace: a.workspace.clone(),
        allow_outside_shells: a.allow_outside_shells,
        llm_host: a.llm_host.clone(),
        ..Default::default()
    };
    let mut engine = engine(a.assets.as_deref(), a.styles.as_deref(), &a.model, settings)?;
    let stop = std::sync::atomic::AtomicBool::new(false);
    proxybuild::daemon::watch::run(&mut engine, &a.recipes, &sources, &mut std::io::stdout(), &stop)
        .map_err(|e| Failure { code: 1, error: anyhow::anyhow!(e) })
}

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
    /// Serve a live 3D preview of the recipes at this address (default 127.0.0.1:8765; port 0
    /// picks a free one): open the printed URL in a browser.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub serve: Option<String>,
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
    let hub = match &a.serve {
        Some(addr) => {
            let names: Vec<String> = a.recipes.iter().map(|r| r.display().to_string()).collect();
            let hub = proxybuild::daemon::preview::Hub::new(&names);
            let server = proxybuild::daemon::preview::serve(addr, hub.clone())
                .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("cannot serve the preview at {addr}: {e}") })?;
            if !server.addr.ip().is_loopback() {
                eprintln!("warning: the preview is served beyond this machine, at {}", server.addr);
            }
            eprintln!("preview: http://{}/", server.addr);
            Some(hub)
        }
        None => None,
    };
    proxybuild::daemon::watch::run(&mut engine, &a.recipes, &sources, &mut std::io::stdout(), &stop, hub.as_deref())
        .map_err(|e| Failure { code: 1, error: anyhow::anyhow!(e) })
}

//! `proxybuild lsp`: the language server on stdin/stdout.

use std::path::PathBuf;

use clap::Args;

use super::Failure;

#[derive(Args)]
pub struct LspArgs {
    /// A folder of extra catalog files (the client's `proxybuild.assets` setting overrides it).
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// A folder of extra style files (the client's `proxybuild.styles` setting overrides it).
    #[arg(long)]
    pub styles: Option<PathBuf>,
    /// Accepted for editors that pass it; stdio is the only transport.
    #[arg(long, hide = true)]
    pub stdio: bool,
}

pub fn run(a: LspArgs) -> Result<(), Failure> {
    let opts = proxybuild::lsp::Options {
        sources: proxybuild::daemon::watch::Sources { assets: a.assets, styles: a.styles },
        build: Default::default(),
    };
    proxybuild::lsp::serve_stdio(opts).map_err(|e| Failure { code: 1, error: e.into() })
}

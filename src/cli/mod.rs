//! The commands of the `proxybuild` binary, one file each: its clap arguments and its body. The
//! pieces several commands share live here: the shell and model options, the engine with a
//! user's assets and styles, [`Failure`] (an error with its exit code: 2 bad usage or input, 1 a
//! failed job) and [`print_out`] (stdout carries only the result).

pub mod attributes;
pub mod batch;
pub mod bench;
pub mod build;
pub mod check;
pub mod dataset;
pub mod eval;
pub mod inspect;
pub mod lsp;
pub mod partition;
pub mod predict;
pub mod render;
pub mod soak;
pub mod sweep;
pub mod train;
pub mod watch;

use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use proxybuild::shell::{LoadOptions, UpAxis};

/// A failure with its exit code.
pub struct Failure {
    pub code: u8,
    pub error: anyhow::Error,
}

impl From<proxybuild::LoadError> for Failure {
    fn from(e: proxybuild::LoadError) -> Self {
        Failure { code: 2, error: e.into() }
    }
}

#[derive(Args, Clone)]
pub struct ModelArgs {
    /// Model file (.bpk with its .json beside it); default the shipped assets/model/encoder.bpk.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Compute backend.
    #[arg(long, value_enum, default_value_t = proxybuild::proxy::Backend::Flex)]
    pub backend: proxybuild::proxy::Backend,
    /// The network's probabilities as they are, without the role table's slope ranges
    /// (rules/roles.toml) ruling roles out.
    #[arg(long)]
    pub raw: bool,
}

impl ModelArgs {
    pub fn load(&self, roles: &proxybuild::roles::RoleTable) -> Result<proxybuild::proxy::Model, Failure> {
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
pub struct ShellArgs {
    /// Shell file: Wavefront OBJ, glTF/GLB, CityJSON (.city.json) or CityJSONSeq (.city.jsonl).
    pub shell: PathBuf,
    /// Only this object (CityJSON object id, OBJ o/g name, glTF node name).
    #[arg(long)]
    pub object: Option<String>,
    /// CityJSON level of detail (e.g. 2.2); default the highest 3D LoD of each object.
    #[arg(long)]
    pub lod: Option<String>,
    /// Weld vertices closer than this fraction of the shell's bounding-box diagonal.
    #[arg(long, default_value_t = 1e-4, value_parser = parse_tolerance)]
    pub weld: f64,
    /// Up axis of OBJ and glTF files: auto detects Y or Z from the shape where it tells, else Z for OBJ and Y for glTF.
    #[arg(long, value_enum, default_value_t = UpAxis::Auto)]
    pub up: UpAxis,
}

/// Loads the shells; with `partition`, each coarse one cut into storeys and bays as a recipe's
/// default `partition auto` cuts it (default sizes), so the ids shown are those a recipe names.
pub fn load_shells(a: &ShellArgs, partition: bool) -> Result<Vec<proxybuild::shell::Shell>, Failure> {
    let opts = partition.then(proxybuild::dataset::partition::PartitionOptions::default);
    let shells = proxybuild::shell::load(&a.shell, &a.options())?;
    Ok(shells.into_iter().map(|s| proxybuild::dataset::partition::subdivide(s, opts).0).collect())
}

pub fn parse_tolerance(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && (0.0..0.1).contains(&v) { Ok(v) } else { Err(format!("{s} must be in [0, 0.1)")) }
}

impl ShellArgs {
    pub fn options(&self) -> LoadOptions {
        LoadOptions {
            object: self.object.clone(),
            lod: self.lod.clone(),
            weld_relative: self.weld,
            up: self.up,
            root: None,
        }
    }
}

/// The engine for `build` and `watch`: the shipped tables, the library with a user's assets, the
/// style rules with a user's styles, the model.
pub fn engine(
    assets: Option<&std::path::Path>,
    styles: Option<&std::path::Path>,
    model: &ModelArgs,
    settings: proxybuild::engine::Settings,
) -> Result<proxybuild::engine::Engine, Failure> {
    let roles = proxybuild::roles::RoleTable::shipped();
    let params = proxybuild::params::ParamTable::shipped();
    let lib = load_library(&roles, &params, assets)?;
    let book = load_book(&params, styles)?;
    let model = model.load(&roles)?;
    Ok(proxybuild::engine::Engine::new(roles, params, lib, book, model, settings))
}

pub fn load_library(
    roles: &proxybuild::roles::RoleTable,
    params: &proxybuild::params::ParamTable,
    assets: Option<&std::path::Path>,
) -> Result<proxybuild::library::Library, Failure> {
    let user = match assets {
        Some(d) => proxybuild::library::load_dir(d).map_err(|e| Failure { code: 2, error: e.into() })?,
        None => Vec::new(),
    };
    proxybuild::library::Library::from_files(roles, params, user).map_err(|e| Failure { code: 2, error: e.into() })
}

pub fn load_book(
    params: &proxybuild::params::ParamTable,
    styles: Option<&std::path::Path>,
) -> Result<proxybuild::attrs::rules::RuleBook, Failure> {
    match styles {
        Some(d) => proxybuild::attrs::rules::RuleBook::with_dir(d, params),
        None => proxybuild::attrs::rules::RuleBook::shipped(params),
    }
    .map_err(|e| Failure { code: 2, error: e.into() })
}

/// Write to stdout; a closed pipe (e.g. `| head`) is not an error.
pub fn print_out(text: &str) -> Result<(), Failure> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Failure { code: 1, error: e.into() }),
    }
}

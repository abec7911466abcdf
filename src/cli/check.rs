//! `proxybuild check`: compiler-style diagnostics for recipes, with stable codes; exit 1 on errors (a pre-commit hook).

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, print_out};
use proxybuild::engine::Diag;
use proxybuild::shell::{self, LoadOptions};

#[derive(Args)]
pub struct CheckArgs {
    /// Recipe files.
    #[arg(required = true)]
    pub recipes: Vec<PathBuf>,
    /// The folder outputs must stay inside (default: the recipe's folder).
    #[arg(long)]
    pub workspace: Option<PathBuf>,
    /// Diagnostics as JSON.
    #[arg(long)]
    pub json: bool,
    /// A folder of style files (`*.toml`) beside the shipped ones, as `build --styles` takes:
    /// a style's facade rhythm decides where coarse walls are cut, so the slot ids agree.
    #[arg(long)]
    pub styles: Option<PathBuf>,
    /// A folder of extra assets (catalog `*.toml` with their glTF meshes), as `build --assets`
    /// takes: `asset` statements are checked against the same library.
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// Only what can be known before the proxy is predicted (the recipe, its includes, assets,
    /// style words, shell and slot ids): no model, no placement, so no collision, infeasible or
    /// fallback diagnostics. Without it, `check` builds each recipe as `build` does (writing
    /// nothing) and reports every diagnostic `build` would.
    #[arg(long)]
    pub no_build: bool,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Your own Ollama host for the LLM attribute source, as `build --llm-host` takes.
    #[arg(long)]
    pub llm_host: Option<String>,
}

pub fn run(a: CheckArgs) -> Result<(), Failure> {
    let (mut text, mut all, mut errors) = (String::new(), Vec::new(), 0);
    let roles = proxybuild::roles::RoleTable::shipped();
    let params = proxybuild::params::ParamTable::shipped();
    let book = super::load_book(&params, a.styles.as_deref())?;
    let lib = super::load_library(&roles, &params, a.assets.as_deref())?;
    let tables = Tables { roles: &roles, params: &params, book: &book, lib: &lib };
    // As `build` runs: the user named these recipes, so their shells may be anywhere; outputs
    // (not written here) must stay in the workspace.
    let mut engine = match a.no_build {
        true => None,
        false => Some(super::engine(
            a.assets.as_deref(),
            a.styles.as_deref(),
            &a.model,
            proxybuild::engine::Settings {
                workspace: a.workspace.clone(),
                allow_outside_shells: true,
                llm_host: a.llm_host.clone(),
                ..Default::default()
            },
        )?),
    };
    for path in &a.recipes {
        let diagnostics = match engine.as_mut() {
            Some(e) => build_one(e, path)?,
            None => check_one(path, a.workspace.as_deref(), &tables)?.into_iter().map(Diag::from_check).collect(),
        };
        let name = path.display().to_string();
        for d in &diagnostics {
            errors += usize::from(d.severity == proxybuild::recipe::check::Severity::Error);
            text += &d.render(&name);
            text.push('\n');
        }
        all.push(serde_json::json!({"file": name, "diagnostics": diagnostics}));
    }
    let out = if a.json { serde_json::to_string_pretty(&all).unwrap_or_default() + "\n" } else { text };
    print_out(&out)?;
    if errors > 0 {
        return Err(Failure { code: 1, error: anyhow::anyhow!("{errors} error(s) in {} recipe(s)", a.recipes.len()) });
    }
    Ok(())
}

/// Build one recipe as `build` does, writing nothing: every diagnostic `build` gives.
fn build_one(engine: &mut proxybuild::engine::Engine, path: &std::path::Path) -> Result<Vec<Diag>, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{}: cannot read recipe: {e}", path.display()) })?;
    let o = engine.compute(path, &text);
    Ok(o.diagnostics)
}

/// What every recipe is checked against: the tables, the style rules and the asset library.
struct Tables<'a> {
    roles: &'a proxybuild::roles::RoleTable,
    params: &'a proxybuild::params::ParamTable,
    book: &'a proxybuild::attrs::rules::RuleBook,
    lib: &'a proxybuild::library::Library,
}

/// Parse and check one recipe (loading its shell for the slot ids, without the model): every
/// diagnostic `build` gives before it predicts — the recipe's, the assets', the style text's,
/// the shell's and its slot ids'.
fn check_one(
    path: &std::path::Path,
    workspace: Option<&std::path::Path>,
    t: &Tables,
) -> Result<Vec<proxybuild::recipe::check::Diagnostic>, Failure> {
    use proxybuild::recipe::{self, check};
    let Tables { roles, params, book, lib } = *t;
    let src = std::fs::read_to_string(path)
        .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{}: cannot read recipe: {e}", path.display()) })?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    let workspace = workspace.map(|w| w.to_path_buf()).unwrap_or_else(|| dir.to_path_buf());
    let (recipe, parse_errors) = recipe::parse(&src);
    let read = |p: &std::path::Path| std::fs::read_to_string(p);
    let allowed =
        |p: &std::path::Path| check::inside(&proxybuild::io::normalize(&workspace), &proxybuild::io::normalize(p));
    let expanded = recipe::include::expand(recipe, path, &recipe::include::Files { read: &read, allowed: &allowed });
    let recipe = expanded.recipe;
    let (header, mut diags) = check::check_recipe(&recipe, &parse_errors, roles, params, dir, &workspace);
    diags.extend(expanded.diagnostics);
    diags.extend(check::check_assets(&recipe, lib, roles));
    if let Some(st) = &header.style {
        diags.extend(check::style_unmatched(st, &book.unmatched(&st.node)));
    }
    if let Some(sh) = &header.shell {
        let up = header.up.as_ref().map_or(shell::UpAxis::Auto, |u| u.node);
        let opts = LoadOptions {
            object: header.object.as_ref().map(|o| o.node.clone()),
            up,
            root: Some(workspace.clone()),
            ..Default::default()
        };
        match shell::load(&dir.join(&sh.node), &opts) {
            Ok(shells) => {
                if shells.len() > 1 && header.object.is_none() {
                    diags.push(check::several_buildings(sh, shells.len(), shells[0].object.as_deref()));
                } else if let Some(s) = shells.into_iter().next() {
                    // Slot ids refer to the shell the proxy sees: scaled, and cut where `partition` cuts.
                    let rhythm = book.facade(header.style.as_ref().map_or("", |s| s.node.as_str())).0;
                    let base = rhythm.apply(proxybuild::dataset::partition::PartitionOptions::default());
                    let (s, _) = header.prepare(s, base);
                    diags.extend(check::check_slots(&recipe, s.faces.len(), s.edges.len()));
                }
            }
            Err(e) => diags.push(check::shell_error(&e, &header)),
        }
    }
    diags.sort_by_key(|d| (d.span.line, d.span.col));
    Ok(diags)
}

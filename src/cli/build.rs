//! `proxybuild build`: builds a recipe: the proxy, every active slot's asset retrieved and placed under hard constraints, a GLB.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, engine, print_out};

#[derive(Args)]
pub struct BuildArgs {
    /// The recipe.
    pub recipe: PathBuf,
    /// Output GLB (default: the recipe's `output`, else RECIPE.glb beside it).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// A folder of extra catalog files (`*.toml` with `[[asset]]` entries, glTF files beside them).
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// A folder of extra style files (as in rules/styles/).
    #[arg(long)]
    pub styles: Option<PathBuf>,
    /// Place the best candidate at full size with no containment, support or collision test (the paper's ablation).
    #[arg(long)]
    pub no_constraints: bool,
    /// A GLB in flat colours, without the procedural textures (brick, tiles, timber, …).
    #[arg(long)]
    pub no_textures: bool,
    /// The level of detail: low, medium or high (over the recipe's `detail`; default medium).
    #[arg(long, value_parser = parse_detail)]
    pub detail: Option<proxybuild::instantiate::Detail>,
    /// Top-K candidates per slot.
    #[arg(long, default_value_t = 5)]
    pub top_k: usize,
    /// Score weights ω_text,ω_geom,ω_param.
    #[arg(long, default_value = "1.5,1.2,0.8", value_parser = parse_weights)]
    pub weights: [f64; 3],
    #[command(flatten)]
    pub model: ModelArgs,
    /// Your own Ollama host for the LLM attribute source (replaces the host of proxybuild.toml; may be another machine).
    #[arg(long)]
    pub llm_host: Option<String>,
    /// The report as JSON: slots, diagnostics, NCR, stage times.
    #[arg(long)]
    pub json: bool,
}

pub fn parse_detail(s: &str) -> Result<proxybuild::instantiate::Detail, String> {
    proxybuild::instantiate::Detail::parse(s).ok_or_else(|| format!("'{s}': low, medium or high"))
}

pub fn parse_weights(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> =
        s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("'{x}': {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [a, b, c] if v.iter().all(|x| x.is_finite() && *x >= 0.0) && a + b + c > 0.0 => Ok([a, b, c]),
        _ => Err("three non-negative numbers, not all zero, e.g. 1.5,1.2,0.8".into()),
    }
}

pub fn run(a: BuildArgs) -> Result<(), Failure> {
    let start = std::time::Instant::now();
    let name = a.recipe.display().to_string();
    // The user named this recipe on the command line: its shell may live anywhere; outputs stay
    // inside the recipe's folder.
    let settings = proxybuild::engine::Settings {
        allow_outside_shells: true,
        build: build_options(a.no_constraints, a.top_k, a.weights),
        textures: !a.no_textures,
        detail: a.detail,
        llm_host: a.llm_host.clone(),
        ..Default::default()
    };
    let mut engine = engine(a.assets.as_deref(), a.styles.as_deref(), &a.model, settings)?;
    let text = std::fs::read_to_string(&a.recipe)
        .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{name}: cannot read recipe: {e}") })?;
    let mut o = engine.compute(&a.recipe, &text);
    if let Some(fault) = o.fault.take() {
        return Err(Failure { code: 1, error: fault.into() });
    }
    if let Some(out) = &a.out {
        o.output = Some(out.clone());
    }
    let recipe_diags: Vec<&proxybuild::engine::Diag> = o.diagnostics.iter().filter(|d| d.slots.is_empty()).collect();
    for d in recipe_diags.iter().filter(|d| d.severity != proxybuild::recipe::check::Severity::Error) {
        eprintln!("{}", d.render(&name));
    }
    let Some(b) = o.building.clone() else {
        let errors: Vec<String> = recipe_diags
            .iter()
            .filter(|d| d.severity == proxybuild::recipe::check::Severity::Error)
            .map(|d| d.render(&name))
            .collect();
        return Err(Failure { code: 1, error: anyhow::anyhow!("{}", errors.join("\n")) });
    };
    let t = std::time::Instant::now();
    let out = proxybuild::engine::write_output(&o)
        .map_err(|e| Failure {
            code: 1,
            error: anyhow::anyhow!("{}: {e}", o.output.as_ref().map(|p| p.display().to_string()).unwrap_or_default()),
        })?
        .unwrap_or_default();
    let mut timings = b.timings_ms.clone();
    for (k, v) in o.timings_ms.iter().filter(|(k, _)| !["build", "total", "shell"].contains(&k.as_str())) {
        timings.insert(k.clone(), *v);
    }
    timings.insert("write".into(), t.elapsed().as_secs_f64() * 1e3);
    timings.insert("total".into(), start.elapsed().as_secs_f64() * 1e3);
    let timings: std::collections::BTreeMap<&String, f64> =
        timings.iter().map(|(k, v)| (k, (v * 1000.0).round() / 1000.0)).collect();
    let bytes = o.glb.as_ref().map_or(0, |g| g.len());
    if a.json {
        let report = serde_json::json!({
            "output": out.display().to_string(),
            "slots": b.slots,
            "diagnostics": b.diagnostics,
            "ncr": proxybuild::geom::round6(b.ncr),
            "colliding": b.colliding,
            "components": b.components.len(),
            "triangles": b.triangle_count(),
            "bytes": bytes,
            "detail": b.detail,
            "budget": o.budget,
            "timings_ms": timings,
        });
        return print_out(&(serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"));
    }
    let counts = proxybuild::instantiate::summary(&b);
    let mut text = String::new();
    for d in o.diagnostics.iter().filter(|d| !d.slots.is_empty()) {
        text += &d.render(&name);
        text.push('\n');
    }
    text += &format!(
        "{}: {} slots ({} placed, {} fallback, {} infeasible), {} components, {} triangles at {} detail, {} textures, NCR {:.1}%, {:.0} ms\n",
        out.display(),
        b.slots.len(),
        counts.get("placed").unwrap_or(&0),
        counts.get("fallback").unwrap_or(&0),
        counts.get("infeasible").unwrap_or(&0),
        b.components.len(),
        b.triangle_count(),
        b.detail,
        o.budget.map_or(0, |g| g.textures),
        b.ncr * 100.0,
        start.elapsed().as_secs_f64() * 1e3
    );
    print_out(&text)
}

fn build_options(no_constraints: bool, top_k: usize, [w1, w2, w3]: [f64; 3]) -> proxybuild::instantiate::Options {
    proxybuild::instantiate::Options {
        constraints: !no_constraints,
        top_k: top_k.max(1),
        weights: proxybuild::instantiate::score::Weights { text: w1, geom: w2, param: w3, ..Default::default() },
        detail: Default::default(),
    }
}

//! `proxybuild attributes`: the recipe's style text as θ_r per role and θ_i per active slot.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, engine, print_out};

#[derive(Args)]
pub struct AttributesArgs {
    /// The recipe.
    pub recipe: PathBuf,
    /// Your own Ollama host for the LLM attribute source (replaces the host of proxybuild.toml; may be another machine).
    #[arg(long)]
    pub llm_host: Option<String>,
    /// A folder of extra style files (`*.toml`, as in rules/styles/); same names replace shipped ones.
    #[arg(long)]
    pub styles: Option<PathBuf>,
    #[command(flatten)]
    pub model: ModelArgs,
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: AttributesArgs) -> Result<(), Failure> {
    let name = a.recipe.display().to_string();
    let settings =
        proxybuild::engine::Settings { allow_outside_shells: true, llm_host: a.llm_host.clone(), ..Default::default() };
    let mut engine = engine(None, a.styles.as_deref(), &a.model, settings)?;
    let text = std::fs::read_to_string(&a.recipe)
        .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{name}: cannot read recipe: {e}") })?;
    let o = engine.compute(&a.recipe, &text);
    for d in
        o.diagnostics.iter().filter(|d| d.severity != proxybuild::recipe::check::Severity::Error && d.slots.is_empty())
    {
        eprintln!("{}", d.render(&name));
    }
    let Some(out) = o.attrs.as_ref() else {
        let errors: Vec<String> = o
            .diagnostics
            .iter()
            .filter(|d| d.severity == proxybuild::recipe::check::Severity::Error)
            .map(|d| d.render(&name))
            .collect();
        return Err(Failure { code: 1, error: anyhow::anyhow!("{}", errors.join("\n")) });
    };
    if a.json {
        return print_out(&(serde_json::to_string_pretty(&**out).unwrap_or_default() + "\n"));
    }
    let mut text = format!("style \"{}\"\n", out.style_text);
    for (role, ra) in &out.theta_r {
        let n = out.slots.iter().filter(|s| &s.role == role).count();
        let ps: Vec<String> = ra
            .procedural_params_theta_r
            .iter()
            .map(|(k, v)| format!("{k}={}", serde_json::to_string(v).unwrap_or_default()))
            .collect();
        text += &format!(
            "{role:<15} {:<24} {:>4} slot(s){}  {}  [{}]\n",
            ra.style,
            n,
            if ra.active { "" } else { " (off)" },
            ra.semantic_attributes.family,
            ps.join(", ")
        );
    }
    print_out(&text)
}

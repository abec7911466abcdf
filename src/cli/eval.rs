//! `proxybuild eval`: scores a model and the rule baseline on a dataset split, or on real shells by role group.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, print_out};
use proxybuild::shell::{self, LoadOptions};

#[derive(Args)]
pub struct EvalArgs {
    /// A dataset folder (with the split inside), or real shell files / folders of them with
    /// semantic surfaces (CityJSON), scored by role group.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Split of a dataset folder.
    #[arg(long, default_value = "test")]
    pub split: String,
    #[command(flatten)]
    pub model: ModelArgs,
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: EvalArgs) -> Result<(), Failure> {
    use proxybuild::proxy::{baseline, data, eval::Scores, report::Grouped, train::evaluate_model_and_raw};
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = a.model.load(&roles)?;
    // Unless --raw asks for the network alone, the network's own scores (without the role
    // table's slope ranges) are reported beside the model's.
    let with_raw = !model.raw;
    let is_dataset = a.data.len() == 1 && a.data[0].join(&a.split).is_dir();
    if is_dataset {
        let samples =
            data::load_split(&a.data[0], &a.split, &roles).map_err(|e| Failure { code: 2, error: e.into() })?;
        let (admitted, net) = evaluate_model_and_raw(&model, &samples, &roles);
        let (scores, raw) = if with_raw { (admitted, Some(net)) } else { (net, None) };
        let base = baseline::evaluate(&samples, &roles);
        if a.json {
            let mut v = serde_json::to_value(&scores).unwrap_or_default();
            v["baseline"] = serde_json::to_value(&base).unwrap_or_default();
            if let Some(r) = &raw {
                let mut r = serde_json::to_value(r).unwrap_or_default();
                if let Some(o) = r.as_object_mut() {
                    o.retain(|k, _| k.ends_with("_acc") || k.ends_with("_macro_f1"));
                }
                v["raw"] = r;
            }
            v["split"] = a.split.clone().into();
            v["buildings"] = samples.len().into();
            return print_out(&(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"));
        }
        let line = |name: &str, s: &Scores| {
            format!(
                "{name:<9} face acc {:.4}  macro-F1 {:.4}   edge acc {:.4}  macro-F1 {:.4}\n",
                s.face_acc, s.face_macro_f1, s.edge_acc, s.edge_macro_f1
            )
        };
        let mut text = format!(
            "{} / {}: {} buildings, {} faces, {} edges\n",
            a.data[0].display(),
            a.split,
            samples.len(),
            scores.faces,
            scores.edges
        );
        text += &line("model", &scores);
        if let Some(r) = &raw {
            text += &line("raw net", r);
        }
        text += &line("baseline", &base);
        text += "role              precision  recall     F1   (model)   F1 (baseline)  support\n";
        for (name, r) in &scores.per_role {
            let b = base.per_role.get(name).map_or(0.0, |b| b.f1);
            text += &format!(
                "{name:<17} {:>9.4} {:>7.4} {:>7.4}   {:>14.4} {:>8}\n",
                r.precision, r.recall, r.f1, b, r.support
            );
        }
        return print_out(&text);
    }
    // Real shells with semantic surfaces: grouped accuracy.
    let mut files = Vec::new();
    for p in &a.data {
        if p.is_dir() {
            let mut inner: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| Failure { code: 2, error: anyhow::anyhow!("{}: {e}", p.display()) })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    use proxybuild::shell::Format;
                    matches!(Format::from_name(f), Some(Format::CityJson | Format::CityJsonSeq | Format::CityGml))
                })
                .collect();
            inner.sort();
            files.extend(inner);
        } else {
            files.push(p.clone());
        }
    }
    let (mut net, mut rules, mut raw) = (Grouped::default(), Grouped::default(), Grouped::default());
    let mut per_file = Vec::new();
    for f in &files {
        let shells = shell::load(f, &LoadOptions::default())?;
        let (mut fnet, mut frules) = (Grouped::default(), Grouped::default());
        for s in &shells {
            let g = proxybuild::graph::build(s);
            // One forward pass: the network's own roles, then the slope ranges applied to them.
            let rp = model.predict_shell_raw(s, &g);
            let r = rp.face_roles();
            let p = if with_raw { model.admit(rp, &g).face_roles() } else { r.clone() };
            let (b, _) = baseline::predict(s, &g, &roles);
            for (acc, roles_of) in [(&mut net, &p), (&mut fnet, &p), (&mut rules, &b), (&mut frules, &b)] {
                acc.add(s, &g, roles_of, &roles);
            }
            if with_raw {
                raw.add(s, &g, &r, &roles);
            }
        }
        per_file.push(serde_json::json!({"file": f.display().to_string(), "shells": shells.len(), "model": fnet, "baseline": frules}));
    }
    if net.faces == 0 {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!(
                "no faces with semantic surface types (WallSurface, RoofSurface, GroundSurface) in {}",
                files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
            ),
        });
    }
    if a.json {
        let mut v = serde_json::json!({"grouped_acc": net.accuracy, "faces": net.faces, "model": net, "baseline": rules, "files": per_file});
        if with_raw {
            v["raw"] = serde_json::to_value(&raw).unwrap_or_default();
        }
        return print_out(&(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"));
    }
    let mut text = String::new();
    for pf in &per_file {
        text += &format!(
            "{}: {} shells, model {:.4}, baseline {:.4} ({} surfaces)\n",
            pf["file"].as_str().unwrap_or(""),
            pf["shells"],
            pf["model"]["accuracy"].as_f64().unwrap_or(0.0),
            pf["baseline"]["accuracy"].as_f64().unwrap_or(0.0),
            pf["model"]["faces"]
        );
    }
    text += &format!(
        "grouped accuracy: model {:.4}, baseline {:.4} over {} surfaces\n",
        net.accuracy, rules.accuracy, net.faces
    );
    if with_raw {
        text += &format!("  the network without the slope ranges (--raw): {:.4}\n", raw.accuracy);
    }
    for (t, g) in &net.per_type {
        let b = rules.per_type.get(t).map_or(0.0, |b| b.accuracy);
        text += &format!(
            "  {t:<14} {:>6} surfaces  model {:.4}  baseline {:.4}  predicted {:?}\n",
            g.faces, g.accuracy, b, g.predicted
        );
    }
    // Real openings (LoD3 Window and Door surfaces): recall, beside the rule baseline's.
    for (t, g) in &net.openings {
        let b = rules.openings.get(t).map_or(0.0, |b| b.accuracy);
        text += &format!(
            "  {t:<14} {:>6} surfaces  recall: model {:.4}  baseline {:.4}  predicted {:?}\n",
            g.faces, g.accuracy, b, g.predicted
        );
    }
    for (t, g) in &net.per_opening {
        let b = rules.per_opening.get(t).map_or(0.0, |b| b.accuracy);
        text += &format!(
            "  {t:<14} {:>6} openings  recall: model {:.4}  baseline {:.4}  (by each one's largest polygon) predicted {:?}\n",
            g.faces, g.accuracy, b, g.predicted
        );
    }
    if net.reveals.faces > 0 {
        let b = rules.reveals.accuracy;
        let g = &net.reveals;
        text += &format!(
            "  reveals        {:>6} surfaces  (WallSurface at a slope outside wall's range: sills, soffits, splays; in WallSurface above)\n                                  wall: model {:.4}  baseline {:.4}  predicted {:?}\n",
            g.faces, g.accuracy, b, g.predicted
        );
    }
    print_out(&text)
}

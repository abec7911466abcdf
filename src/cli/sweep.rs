//! `proxybuild bench --sweep`: every building of the fixtures through `batch` in many styles at
//! every level of detail, GLB and CityJSON written, counting per style and level what a city
//! modeller would meet: panics (internal errors), timeouts, buildings refused, infeasible slots
//! and the Non-Collision Rate. Exit 1 when any building panicked or timed out.

use std::path::PathBuf;

use proxybuild::instantiate::Detail;

use super::Failure;
use super::batch::{BatchArgs, OutFormat, execute};

/// The styles of a sweep, in order (`--sweep-styles N` takes the first N): the shipped styles'
/// range, from frames and glass to stone and timber.
pub const STYLES: [&str; 14] = [
    "a medieval house with classic half-timbered walls and small arched windows",
    "a victorian terrace in red brick with slate roofs",
    "a modern glass office building",
    "a gothic church with pointed arches and tall lancet windows",
    "a neoclassical building with columns and a stone cornice",
    "an industrial warehouse with steel columns and large windows",
    "a japanese machiya with hinoki beams",
    "a swiss chalet with carved wooden balconies",
    "a brutalist concrete block",
    "an art deco building",
    "a dutch canal house in dark brick",
    "a tudor house with black timbers on white plaster",
    "a scandinavian house in painted wood",
    "a mediterranean villa with terracotta roofs and shutters",
];

/// What the sweep runs.
pub struct Sweep {
    pub inputs: Vec<PathBuf>,
    pub styles: usize,
    pub levels: Vec<Detail>,
    /// At medium and high, only every n-th style of the sweep's (all of them at low).
    pub sample: usize,
    pub jobs: Option<usize>,
    pub timeout_s: f64,
    pub model: super::ModelArgs,
}

/// The fixtures a sweep reads by default: every shell file of `PROXYBUILD_SHARED_DATA`, else
/// `../shared/data`, in its `cityjson`, `citygml`, `obj` and `gltf` folders.
pub fn default_inputs() -> Vec<PathBuf> {
    let root = std::env::var_os("PROXYBUILD_SHARED_DATA").map(PathBuf::from).unwrap_or_else(|| "../shared/data".into());
    ["cityjson", "citygml", "obj", "gltf"].iter().map(|d| root.join(d)).filter(|d| d.is_dir()).collect()
}

/// One style at one level over every input.
#[derive(serde::Serialize)]
struct Cell {
    style: String,
    detail: Detail,
    buildings: usize,
    ok: usize,
    /// Failed with an error about the input (unreadable, out of range): the user's to fix.
    refused: usize,
    /// Internal errors: our bug.
    panics: usize,
    timed_out: usize,
    slots: usize,
    infeasible: usize,
    /// Mean over the buildings built.
    ncr: f64,
    seconds: f64,
    /// The first few internal errors, with their building.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    findings: Vec<String>,
}

pub fn run(s: &Sweep) -> Result<serde_json::Value, Failure> {
    let fail = |e: std::io::Error| Failure { code: 1, error: e.into() };
    if s.inputs.is_empty() {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!("no fixtures to sweep: give folders or files, or set PROXYBUILD_SHARED_DATA"),
        });
    }
    let dir = std::env::temp_dir().join(format!("proxybuild-sweep-{}", std::process::id()));
    let mut cells = Vec::new();
    for &detail in &s.levels {
        for (k, style) in STYLES.iter().take(s.styles.max(1)).enumerate() {
            if detail != Detail::Low && k % s.sample.max(1) != 0 {
                continue;
            }
            let out = dir.join("out");
            let _ = std::fs::remove_dir_all(&out);
            let args = BatchArgs {
                inputs: s.inputs.clone(),
                out: out.clone(),
                style: Some(style.to_string()),
                recipe: None,
                style_by: None,
                jobs: s.jobs,
                resume: false,
                retry_failed: false,
                building_timeout: s.timeout_s,
                assets: None,
                styles: None,
                lod: None,
                format: vec![OutFormat::Glb, OutFormat::Cityjson],
                textures: false,
                detail,
                model: s.model.clone(),
                json: false,
            };
            let o = execute(&args)?;
            let text = std::fs::read_to_string(&o.report).map_err(fail)?;
            cells.push(cell(style, detail, &text, o.seconds));
            eprintln!("{}", line(cells.last().expect("just pushed")));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let total = |f: fn(&Cell) -> usize| cells.iter().map(f).sum::<usize>();
    Ok(serde_json::json!({
        "inputs": s.inputs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "builds": total(|c| c.buildings),
        "panics": total(|c| c.panics),
        "timed_out": total(|c| c.timed_out),
        "refused": total(|c| c.refused),
        "infeasible": total(|c| c.infeasible),
        "slots": total(|c| c.slots),
        "cells": cells,
    }))
}

/// A cell's counts from its batch report.
fn cell(style: &str, detail: Detail, report: &str, seconds: f64) -> Cell {
    let mut c = Cell {
        style: style.into(),
        detail,
        buildings: 0,
        ok: 0,
        refused: 0,
        panics: 0,
        timed_out: 0,
        slots: 0,
        infeasible: 0,
        ncr: 0.0,
        seconds: (seconds * 100.0).round() / 100.0,
        findings: Vec::new(),
    };
    let mut ncr = 0.0;
    for l in report.lines().filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok()) {
        c.buildings += 1;
        let n = |k: &str| l[k].as_u64().unwrap_or(0) as usize;
        let error = l["error"].as_str().unwrap_or_default();
        match l["state"].as_str().unwrap_or_default() {
            "ok" => {
                c.ok += 1;
                c.slots += n("slots");
                c.infeasible += n("infeasible");
                ncr += l["ncr"].as_f64().unwrap_or(0.0);
            }
            "timed_out" => {
                c.timed_out += 1;
                c.findings.push(format!("{}: {error}", l["id"].as_str().unwrap_or_default()));
            }
            _ if error.starts_with("internal error") => {
                c.panics += 1;
                c.findings.push(format!("{}: {error}", l["id"].as_str().unwrap_or_default()));
            }
            _ => c.refused += 1,
        }
    }
    c.findings.truncate(5);
    c.ncr = proxybuild::geom::round6(ncr / c.ok.max(1) as f64);
    c
}

fn line(c: &Cell) -> String {
    format!(
        "{:>6} {:<44} {:4} buildings: {:4} ok, {:2} refused, {} panics, {} timed out; {:5} of {:6} slots infeasible; NCR {:.4}; {:.1} s",
        c.detail.name(),
        c.style.chars().take(44).collect::<String>(),
        c.buildings,
        c.ok,
        c.refused,
        c.panics,
        c.timed_out,
        c.infeasible,
        c.slots,
        c.ncr,
        c.seconds
    ) + &c.findings.iter().map(|f| format!("\n         ! {f}")).collect::<String>()
}

/// The sweep as a table.
pub fn human(r: &serde_json::Value) -> String {
    let inputs: Vec<&str> = r["inputs"].as_array().into_iter().flatten().filter_map(|v| v.as_str()).collect();
    let mut out = format!("sweep of {}\n", inputs.join(", "));
    for c in r["cells"].as_array().into_iter().flatten() {
        let style = c["style"].as_str().unwrap_or_default();
        out += &format!(
            "{:>6} {:<44} {:4} buildings: {:4} ok, {:2} refused, {} panics, {} timed out; {:5} of {:6} slots infeasible; NCR {:.4}\n",
            c["detail"].as_str().unwrap_or_default(),
            style.chars().take(44).collect::<String>(),
            c["buildings"],
            c["ok"],
            c["refused"],
            c["panics"],
            c["timed_out"],
            c["infeasible"],
            c["slots"],
            c["ncr"].as_f64().unwrap_or(0.0)
        );
        for f in c["findings"].as_array().into_iter().flatten() {
            out += &format!("         ! {}\n", f.as_str().unwrap_or_default());
        }
    }
    out + &format!(
        "{} builds: {} panics, {} timed out, {} refused; {} of {} slots infeasible\n",
        r["builds"], r["panics"], r["timed_out"], r["refused"], r["infeasible"], r["slots"]
    )
}

//! End-to-end: `proxybuild attributes` turns a recipe's style text into θ_r per role and θ_i per
//! active slot; pins and overrides win; a recipe with errors prints them and builds nothing.

mod common;

use std::path::Path;

use common::*;
use serde_json::Value;

fn recipe(dir: &Path, body: &str) -> String {
    let house = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/house.obj");
    let p = dir.join("r.proxy");
    // The house's own faces (its coarse walls stay whole), as the slot ids below name them.
    std::fs::write(&p, format!("shell \"{}\"\n{body}partition off\n", house.display())).unwrap();
    p.to_string_lossy().into_owned()
}

fn attributes(dir: &Path, body: &str) -> Value {
    let o = run(&["attributes", &recipe(dir, body), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn styles_pins_and_overrides() {
    let dir = tempfile::tempdir().unwrap();
    let gothic = attributes(dir.path(), "style \"a gothic chapel\"\nface 2 = window\n");
    let modern = attributes(dir.path(), "style \"a modern minimalist house\"\nface 2 = window\n");
    let (g, m) = (&gothic["theta_r"]["window"], &modern["theta_r"]["window"]);
    assert_eq!(g["style"], "gothic");
    assert_eq!(g["procedural_params_theta_r"]["head_profile"], "pointed");
    assert_eq!(m["procedural_params_theta_r"]["head_profile"], "flat");
    assert_ne!(g["semantic_attributes"]["family"], m["semantic_attributes"]["family"]);
    // The overridden face is an active window slot with its own θ_i.
    let slot = |v: &Value, kind: &str, id: u64| {
        v["slots"].as_array().unwrap().iter().find(|s| s["kind"] == kind && s["id"] == id).cloned()
    };
    let w = slot(&gothic, "face", 2).expect("face 2 is a slot");
    assert_eq!(
        (w["role"].as_str(), w["overridden"].as_bool(), w["prob"].as_f64()),
        (Some("window"), Some(true), Some(1.0))
    );
    let recess = w["theta_i"]["recess_depth_m"].as_f64().unwrap();
    assert!(recess <= 0.6 - 0.05 + 1e-9, "clamped to the wall: {recess}");
    assert!(w["theta_i"]["width_m"].as_f64().unwrap() > 1.0);

    // Pins: for the role, then for one slot; an asset pin; an edge chosen by a where-selector.
    let v = attributes(
        dir.path(),
        "style \"a gothic chapel\"\nface 2 = window\nwindow.head_profile = arched\nface 2 window.mullion_grid = [5, 1]\nface 2 asset = \"win_lancet_gothic\"\nedges where slope > 80 and z_min < 0.1 = pillar\n",
    );
    assert_eq!(v["theta_r"]["window"]["procedural_params_theta_r"]["head_profile"], "arched");
    let w = slot(&v, "face", 2).unwrap();
    assert_eq!(w["theta_i"]["mullion_grid"], serde_json::json!([5, 1]));
    assert_eq!(w["asset"], "win_lancet_gothic");
    let pillars: Vec<&Value> =
        v["slots"].as_array().unwrap().iter().filter(|s| s["role"] == "pillar" && s["overridden"] == true).collect();
    assert!(pillars.len() >= 2, "the porch posts and wall corners stand on the ground: {}", pillars.len());
    for p in &pillars {
        assert!(p["theta_i"]["length_m"].as_f64().unwrap() > 0.5);
    }

    // Turning a role off: no railing slot survives "without balconies" unless overridden.
    let v = attributes(dir.path(), "style \"a modern villa without balconies\"\n");
    assert_eq!(v["theta_r"]["railing"]["active"], false);
    assert!(v["slots"].as_array().unwrap().iter().all(|s| s["role"] != "railing"));
}

#[test]
fn a_recipe_with_errors_builds_no_attributes() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["attributes", &recipe(dir.path(), "style \"gothic\"\nface 99 = window\n")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains(":3:6: error[unknown-slot]"), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
}

#[test]
fn the_styles_page_lists_every_shipped_style_as_the_rule_files_say() {
    // docs/styles.md is written by tools/styles_doc.py from rules/; a rule change without
    // rerunning it fails here.
    let o = std::process::Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/styles_doc.py"))
        .arg("--check")
        .output()
        .expect("run python3 tools/styles_doc.py --check");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/styles.md")).unwrap();
    let files = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("rules/styles")).unwrap();
    let mut n = 0;
    for f in files {
        let name = f.unwrap().file_name().to_string_lossy().into_owned();
        assert!(page.contains(&format!("`{name}`")), "{name} missing from docs/styles.md");
        n += 1;
    }
    assert!(n >= 40, "{n} style files");
}

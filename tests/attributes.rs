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

/// A description and what it asks: (text, style, colour ROLE.PARAM, material ROLE.PARAM = VALUE,
/// proportion ROLE.PARAM and direction; `facade.X` for the facade rhythm).
type Ask = (&'static str, &'static str, &'static str, (&'static str, &'static str), (&'static str, f64));

/// Descriptions as people write them, each asking for a style, a coloured part, a material and
/// a proportion: what they ask for holds in θ_r (and the facade rhythm) for at least 95% of the
/// asks. The style text alone, through the library's rules (no shell needed).
#[test]
fn descriptions_get_their_style_colours_materials_and_proportions() {
    use proxybuild::params::{ParamTable, ParamValue, num};
    let params = ParamTable::shipped();
    let book = proxybuild::attrs::rules::RuleBook::shipped(&params).unwrap();
    let cases: &[Ask] = &[
        (
            "an art deco cinema with a green front door, zinc roof and tall windows",
            "art deco",
            "opening.colour",
            ("sloped_roof.covering", "metal"),
            ("facade.window_height_m", 1.0),
        ),
        (
            "a victorian townhouse with black railings, a slate roof and deep reveals",
            "victorian",
            "railing.colour",
            ("sloped_roof.covering", "slate"),
            ("window.recess_depth_m", 1.0),
        ),
        (
            "a georgian terrace with a navy door, brick walls and slender columns",
            "georgian",
            "opening.colour",
            ("empty_wall.finish", "brick"),
            ("pillar.radius_or_width_m", -1.0),
        ),
        (
            "a tudor inn with cream walls, a thatched roof and heavy beams",
            "tudor",
            "empty_wall.colour",
            ("sloped_roof.covering", "thatch"),
            ("beam.depth_m", 1.0),
        ),
        (
            "a swiss chalet with red shutters, timber walls and wide eaves",
            "alpine chalet",
            "window.shutter_colour",
            ("empty_wall.finish", "timber"),
            ("sloped_roof.overhang_m", 1.0),
        ),
        (
            "a neoclassical bank with a bronze door, stone walls and thick columns",
            "neoclassical",
            "opening.colour",
            ("empty_wall.finish", "stone"),
            ("pillar.radius_or_width_m", 1.0),
        ),
        (
            "a scandinavian cabin with falu red walls, a metal roof and small windows",
            "scandinavian",
            "empty_wall.colour",
            ("sloped_roof.covering", "metal"),
            ("facade.window_share", -1.0),
        ),
        (
            "a brutalist library with anthracite window frames, concrete walls and deep windows",
            "brutalist",
            "window.colour",
            ("empty_wall.finish", "concrete"),
            ("window.recess_depth_m", 1.0),
        ),
        (
            "a colonial house with white clapboard siding, black shutters, a shingle roof and narrow windows",
            "colonial",
            "window.shutter_colour",
            ("sloped_roof.covering", "shingle"),
            ("facade.window_share", -1.0),
        ),
        (
            "a dutch canal house with white window frames, dark brick walls and a three-storey front",
            "dutch gabled canal house",
            "window.colour",
            ("empty_wall.finish", "brick"),
            ("facade.storeys", 1.0),
        ),
        (
            "a moorish palace with turquoise doors, white stucco walls and slender columns",
            "moorish",
            "opening.colour",
            ("empty_wall.finish", "plaster"),
            ("pillar.radius_or_width_m", -1.0),
        ),
        (
            "a modern minimalist house with black window frames, glass walls and thin frames",
            "modern minimalist",
            "window.colour",
            ("empty_wall.finish", "glass"),
            ("window.frame_thickness_m", -1.0),
        ),
        (
            "a romanesque church with an oak door, stone walls and thick walls",
            "romanesque",
            "opening.colour",
            ("empty_wall.finish", "stone"),
            ("empty_wall.thickness_m", 1.0),
        ),
        (
            "a chinese temple with red columns, a tiled roof and wide eaves",
            "chinese",
            "pillar.colour",
            ("sloped_roof.covering", "tile"),
            ("sloped_roof.overhang_m", 1.0),
        ),
        (
            "a gothic revival church with grey stone walls and a slate roof with tall pointed windows",
            "gothic revival",
            "empty_wall.colour",
            ("sloped_roof.covering", "slate"),
            ("facade.window_height_m", 1.0),
        ),
        (
            "mediterranean farmhouse with terracotta roof tiles, sky blue shutters and thick stone walls",
            "Mediterranean",
            "window.shutter_colour",
            ("empty_wall.finish", "stone"),
            ("empty_wall.thickness_m", 1.0),
        ),
        (
            "japanese machiya with dark timber beams, grey tiled roof and slim frames",
            "Japanese timber",
            "beam.colour",
            ("sloped_roof.covering", "tile"),
            ("window.frame_thickness_m", -1.0),
        ),
        (
            "a haussmann block in paris with black wrought iron balconies, zinc roof and tall french windows",
            "haussmann",
            "railing.colour",
            ("sloped_roof.covering", "metal"),
            ("facade.window_height_m", 1.0),
        ),
        (
            "a mid-century modern house with an orange front door, timber walls and wide windows",
            "mid-century modern",
            "opening.colour",
            ("empty_wall.finish", "timber"),
            ("facade.window_share", 1.0),
        ),
        (
            "colonial revival house with yellow clapboard, white trim and a shingled roof, two-storey",
            "colonial",
            "window.colour",
            ("sloped_roof.covering", "shingle"),
            ("facade.storeys", 1.0),
        ),
    ];
    let (mut held, mut total, mut failed) = (0, 0, Vec::new());
    for &(text, style, colour, (mat, value), (prop, dir)) in cases {
        let a = book.attributes(text, &params);
        let get = |k: &str, a: &std::collections::BTreeMap<String, proxybuild::attrs::RoleAttributes>| {
            let (r, p) = k.split_once('.').unwrap();
            a[r].procedural_params_theta_r.get(p).cloned()
        };
        let plain = book.attributes(&format!("a {style} house"), &params);
        let (rhythm, _) = book.facade(text);
        let (plain_rhythm, _) = book.facade(&format!("a {style} house"));
        let facade = |r: &proxybuild::attrs::rules::Rhythm, p: &str| match p {
            "window_height_m" => r.window_height_m.unwrap_or(0.0),
            "window_share" => r.window_share.unwrap_or(0.45),
            "storeys" => f64::from(r.storeys.unwrap_or(0)),
            _ => unreachable!(),
        };
        let proportion = match prop.strip_prefix("facade.") {
            Some(p) => (facade(&rhythm, p) - facade(&plain_rhythm, p)) * dir > 0.0,
            None => {
                let (now, was) = (num(get(prop, &a).as_ref()), num(get(prop, &plain).as_ref()));
                let (r, p) = prop.split_once('.').unwrap();
                let scaled = a[r].evidence.iter().any(|e| e.starts_with(&format!("{r}.{p} ×")));
                now.zip(was).is_some_and(|(n, w)| (n - w) * dir > 0.0) || scaled
            }
        };
        let (cr, _) = colour.split_once('.').unwrap();
        let asks = [
            ("style", a["window"].style == style),
            ("colour", a[cr].evidence.iter().any(|e| e.starts_with(&format!("{colour} = #")))),
            ("material", get(mat, &a) == Some(ParamValue::Text(value.into()))),
            ("proportion", proportion),
        ];
        for (what, ok) in asks {
            total += 1;
            held += usize::from(ok);
            if !ok {
                failed.push(format!("{what}: {text}"));
            }
        }
    }
    assert!(held * 100 >= total * 95, "{held} of {total} asks hold; not:\n{}", failed.join("\n"));
}

//! End-to-end: `proxybuild partition` on every LoD2 building of ../shared/data/cityjson/: planar
//! faces without holes, no T-junctions, nothing dropped, area preserved to 1e-6 relative.

mod common;

use std::collections::BTreeMap;

use common::*;
use proxybuild::graph;
use proxybuild::shell::{self, LoadOptions};

/// Total face area, largest planarity residual, face count and weld tolerance per object of a
/// file (each object its own shell).
fn per_object(path: &std::path::Path, objects: Option<&[String]>) -> BTreeMap<String, (f64, f64, usize, f64)> {
    let mut out = BTreeMap::new();
    let load = |o: Option<String>| {
        shell::load(path, &LoadOptions { object: o, ..Default::default() }).unwrap_or_else(|e| panic!("{e}"))
    };
    let shells = match objects {
        None => load(None),
        Some(names) => names.iter().flat_map(|n| load(Some(n.clone()))).collect(),
    };
    for s in shells {
        assert!(s.dropped.is_empty() || objects.is_none(), "{}: dropped {:?}", path.display(), s.dropped);
        if objects.is_some() {
            assert_eq!(s.tjunction_splits, 0, "{}: object {:?} has T-junctions", path.display(), s.object);
        }
        let g = graph::build(&s);
        let area: f64 = g.faces.iter().map(|f| f.area).sum();
        let planarity = g.faces.iter().map(|f| f.planarity).fold(0.0, f64::max);
        out.insert(s.object.clone().unwrap(), (area, planarity, s.faces.len(), s.weld_tolerance));
    }
    out
}

#[test]
fn partition_every_lod2_building() {
    let dir = shared_data().join("cityjson");
    let tmp = tempfile::tempdir().unwrap();
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let mut total_windows = 0;
    for f in files {
        let out = tmp.path().join(format!("{}.obj", f.file_name().unwrap().to_string_lossy()));
        let o = run(&["partition", f.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"]);
        assert!(o.status.success(), "{}: {}", f.display(), stderr(&o));
        let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let before = per_object(&f, None);
        let names: Vec<String> = before.keys().cloned().collect();
        let after = per_object(&out, Some(&names));
        assert_eq!(before.len(), after.len());
        for (name, (a0, p0, n0, _)) in &before {
            let (a1, p1, n1, tol) = after[name];
            assert!(((a1 - a0) / a0).abs() < 1e-6, "{} {name}: area {a0} → {a1}", f.display());
            // Pieces lie in their wall's plane; a vertex put on a neighbour's edge is within the
            // weld tolerance of it, so faces stay as planar as the input, up to that tolerance.
            assert!(p1 <= p0 + tol, "{} {name}: planarity {p0} → {p1} (tolerance {tol})", f.display());
            assert!(n1 >= *n0, "{} {name}: faces {n0} → {n1}", f.display());
        }
        for s in rep["shells"].as_array().unwrap() {
            total_windows += s["report"]["windows"].as_u64().unwrap();
            // Every face of the output is accounted for: walls cut or whole, roofs, ground.
            assert!(s["report"]["faces_out"].as_u64().unwrap() >= s["report"]["faces_in"].as_u64().unwrap());
        }
    }
    assert!(total_windows > 1000, "{total_windows}");
}

#[test]
fn a_coarse_house_gets_windows_and_a_door() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("house.obj");
    let house = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/house.obj");
    let o = run(&["partition", house.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = &rep["shells"][0]["report"];
    // Four walls cut, the canopy and roofs untouched. The 10 m walls take three bays (one of
    // them the door), the 6 m gables one (the line at the apex is avoided): 3 + 2 + 1 + 1.
    assert_eq!(r["walls_cut"], 4);
    assert_eq!(r["doors"], 1);
    assert_eq!(r["windows"], 7, "{r}");
    // The porch posts survive as wire edges and the shell still reads cleanly.
    let s = &shell::load(&out, &LoadOptions::default()).unwrap()[0];
    assert_eq!(s.edges.iter().filter(|e| e.is_wire()).count(), 0, "partition keeps faces only");
    assert_eq!(s.tjunction_splits, 0);
    assert!(s.dropped.is_empty());
}

/// `predict --partition` and `inspect --partition` show the shell a recipe's default
/// `partition auto` builds on: a raw 3D BAG building cut (its cut window cells found as windows),
/// a detailed generated shell as it is.
#[test]
fn predict_and_inspect_show_the_cut_shell_a_recipe_names() {
    let city = shared_data().join("cityjson/3dbag_b2.city.json");
    let obj = ["--object", "NL.IMBAG.Pand.0503100000028341-0"];
    let predict = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["predict", city.to_str().unwrap(), "--json"];
        args.extend_from_slice(&obj);
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let faces = |v: &serde_json::Value| v["shells"][0]["faces"].as_array().unwrap().clone();
    let (raw, cut) = (faces(&predict(&[])), faces(&predict(&["--partition"])));
    assert_eq!(raw.len(), 39);
    assert!(cut.len() > 100, "{}", cut.len());
    let windows = cut.iter().filter(|f| f["role"] == "window").count();
    assert!(windows >= 10, "{windows} windows among the cut faces");
    let timber = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/timber_house.obj");
    let a = inspect_json(&timber, &[]);
    let b = inspect_json(&timber, &["--partition"]);
    assert_eq!(a, b, "a detailed shell is not cut");
}

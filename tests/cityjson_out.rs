//! Issue 17: CityJSON LoD 3 out. `build -o X.city.json` (and `.city.jsonl`) and `batch --format
//! cityjson` write CityJSON 2.0 that the CityJSON validator (cjval) passes with no error and no
//! warning: the input's objects with their ids, types and attributes, the CRS kept, an LoD 3
//! geometry whose semantic surfaces say what was built, edge components as installations.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use common::*;
use serde_json::Value;

/// Everything cjval reports about a CityJSON file (errors and warnings), as "check: message".
fn problems(doc: &str) -> Vec<String> {
    let v = cjval::CJValidator::from_str(doc);
    summarise(&v)
}

fn summarise(v: &cjval::CJValidator) -> Vec<String> {
    let mut out = Vec::new();
    for (check, summary) in v.validate() {
        out.extend(summary.get_errors().iter().map(|e| format!("{check}: {e}")));
    }
    out
}

/// cjval over a CityJSONSeq stream: the header, then every feature against it.
fn seq_problems(text: &str) -> Vec<String> {
    let mut lines = text.lines();
    let head = lines.next().expect("a header line");
    let mut v = cjval::CJValidator::from_str(head);
    let mut out = summarise(&v);
    for (i, l) in lines.enumerate() {
        if let Err(e) = v.from_str_cjfeature(l) {
            out.push(format!("line {}: {e}", i + 2));
            continue;
        }
        out.extend(summarise(&v).into_iter().map(|p| format!("line {}: {p}", i + 2)));
    }
    out
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The semantic surface types of an object's geometries, with how many surfaces have each.
fn semantic_counts(o: &Value) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for g in o["geometry"].as_array().into_iter().flatten() {
        let surfaces = g["semantics"]["surfaces"].as_array().cloned().unwrap_or_default();
        // A solid's values are nested one array per shell.
        let mut stack: Vec<&Value> = vec![&g["semantics"]["values"]];
        while let Some(v) = stack.pop() {
            match v {
                Value::Array(a) => stack.extend(a),
                Value::Number(n) => {
                    let t = surfaces[n.as_u64().unwrap() as usize]["type"].as_str().unwrap().to_string();
                    *out.entry(t).or_default() += 1;
                }
                _ => {}
            }
        }
    }
    out
}

fn world_vertices(d: &Value) -> Vec<[f64; 3]> {
    let s: Vec<f64> = d["transform"]["scale"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let t: Vec<f64> = d["transform"]["translate"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    d["vertices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            let v: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            [v[0] * s[0] + t[0], v[1] * s[1] + t[1], v[2] * s[2] + t[2]]
        })
        .collect()
}

/// Every vertex a geometry's boundaries name, in their order, in world millimetres.
fn boundary_points(doc: &Value, g: &Value) -> Vec<[i64; 3]> {
    fn walk(v: &Value, out: &mut Vec<u64>) {
        match v {
            Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            v => out.push(v.as_u64().expect("a vertex index")),
        }
    }
    let mut idx = Vec::new();
    walk(&g["boundaries"], &mut idx);
    let world = world_vertices(doc);
    idx.iter().map(|&i| world[i as usize].map(|c| (c * 1000.0).round() as i64)).collect()
}

#[test]
fn a_3dbag_building_comes_back_as_lod3_cityjson_with_its_ids_attributes_and_crs() {
    let tmp = tempfile::tempdir().unwrap();
    // examples/bag_raw.proxy, its shell found wherever the fixtures are (PROXYBUILD_SHARED_DATA).
    let example =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/bag_raw.proxy")).unwrap();
    let shell = shared_data().join("cityjson/3dbag_b2.city.json");
    let text = example.replace("../../shared/data/cityjson/3dbag_b2.city.json", shell.to_str().unwrap());
    assert_ne!(text, example, "the example names the 3D BAG fixture");
    let recipe = tmp.path().join("bag_raw.proxy");
    std::fs::write(&recipe, text).unwrap();
    let out = tmp.path().join("bag.city.json");
    let o = run(&["build", recipe.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    let window_slots = report["slots"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["role"] == "window" && s["asset"].is_string() && s["state"] != "infeasible")
        .count();
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(problems(&text), Vec::<String>::new());
    let d: Value = serde_json::from_str(&text).unwrap();
    let input = read_json(&shared_data().join("cityjson/3dbag_b2.city.json"));
    assert_eq!(d["version"], "2.0");
    assert_eq!(d["metadata"]["referenceSystem"], input["metadata"]["referenceSystem"]);
    // The part the recipe names, and its building with the attributes it had.
    let (part, building) = ("NL.IMBAG.Pand.0503100000028341-0", "NL.IMBAG.Pand.0503100000028341");
    let objects = d["CityObjects"].as_object().unwrap();
    assert_eq!(objects.len(), 2, "{:?}", objects.keys().collect::<Vec<_>>());
    assert_eq!(objects[part]["type"], "BuildingPart");
    assert_eq!(objects[part]["parents"], serde_json::json!([building]));
    assert_eq!(objects[building]["type"], "Building");
    assert_eq!(objects[building]["attributes"], input["CityObjects"][building]["attributes"]);
    assert_eq!(objects[building]["children"], serde_json::json!([part]));
    let g = &objects[part]["geometry"][0];
    assert_eq!((g["type"].as_str(), g["lod"].as_str()), (Some("MultiSurface"), Some("3")));
    // Beside it, the part's own LoD 2.2 solid as the input had it: the same surfaces of the
    // same points, with its semantics.
    let had = &input["CityObjects"][part]["geometry"][0];
    let kept = &objects[part]["geometry"][1];
    assert_eq!((kept["type"].as_str(), kept["lod"].as_str()), (Some("Solid"), Some("2.2")));
    assert_eq!(objects[part]["geometry"].as_array().unwrap().len(), 2);
    assert_eq!(boundary_points(&d, kept), boundary_points(&input, had));
    assert_eq!(kept["semantics"], had["semantics"]);
    // What was built: the cut walls' windows and door, the walls around them, roof and ground.
    let counts = semantic_counts(&objects[part]);
    for t in ["WallSurface", "RoofSurface", "GroundSurface", "Window", "Door"] {
        assert!(counts.get(t).copied().unwrap_or(0) > 0, "no {t}: {counts:?}");
    }
    let windows: BTreeSet<&str> = g["semantics"]["surfaces"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["type"] == "Window")
        .map(|s| s["proxybuild_slot"].as_str().unwrap())
        .collect();
    // One Window surface per window built, and every window cell of the cut is one (29: the
    // gables have theirs, the short band under an eave a 1.1 m window on a low sill, and a band
    // at the top of its cell one hung from the cell's lintel).
    assert_eq!(window_slots, 29, "windows built");
    assert_eq!(windows.len(), window_slots, "one Window surface per window slot: {windows:?}");
    // In place: every vertex within the input's extent (a window frame may stand 0.3 m proud).
    let e: Vec<f64> =
        input["metadata"]["geographicalExtent"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    for v in world_vertices(&d) {
        for k in 0..3 {
            assert!(v[k] >= e[k] - 0.5 && v[k] <= e[k + 3] + 0.5, "vertex {v:?} outside {e:?}");
        }
    }
    // The same building as a one-feature CityJSONSeq stream.
    let seq = tmp.path().join("bag.city.jsonl");
    let o = run(&["build", recipe.to_str().unwrap(), "-o", seq.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&seq).unwrap();
    assert_eq!(text.lines().count(), 2);
    assert_eq!(seq_problems(&text), Vec::<String>::new());
    let f: Value = serde_json::from_str(text.lines().nth(1).unwrap()).unwrap();
    assert_eq!((f["type"].as_str(), f["id"].as_str()), (Some("CityJSONFeature"), Some(building)));
}

#[test]
fn edge_components_are_building_installations_of_their_building() {
    let tmp = tempfile::tempdir().unwrap();
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/timber_house.proxy");
    let out = tmp.path().join("timber.city.json");
    let o = run(&["build", recipe.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(problems(&text), Vec::<String>::new());
    let d: Value = serde_json::from_str(&text).unwrap();
    let objects = d["CityObjects"].as_object().unwrap();
    let (root, building) = objects.iter().find(|(_, o)| o["type"] == "Building").unwrap();
    let installations: Vec<(&String, &Value)> =
        objects.iter().filter(|(_, o)| o["type"] == "BuildingInstallation").collect();
    // One installation per placed edge slot, and one per chimney (the medieval style has one).
    let (chimneys, installations): (Vec<_>, Vec<_>) =
        installations.into_iter().partition(|(_, o)| o["attributes"]["function"] == "chimney");
    assert_eq!(chimneys.len(), 1);
    assert!(chimneys[0].1["attributes"]["proxybuild_slot"].as_str().unwrap().starts_with("face_"));
    assert_eq!(chimneys[0].1["parents"], serde_json::json!([root]));
    let placed_edges = report["slots"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["kind"] == "edge" && s["state"] != "infeasible")
        .count();
    assert_eq!(installations.len(), placed_edges);
    let children: BTreeSet<&str> =
        building["children"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    let functions: BTreeSet<&str> =
        installations.iter().map(|(_, o)| o["attributes"]["function"].as_str().unwrap()).collect();
    assert!(functions.contains("beam") && functions.contains("diagonal_brace"), "{functions:?}");
    for (id, o) in &installations {
        assert_eq!(o["parents"], serde_json::json!([root]));
        assert!(children.contains(id.as_str()));
        assert_eq!(o["geometry"][0]["lod"], "3");
        assert!(o["attributes"]["proxybuild_slot"].as_str().unwrap().starts_with("edge_"));
    }
}

#[test]
fn batch_writes_one_cityjson_per_input_the_same_whatever_the_jobs_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let city = shared_data().join("cityjson/3dbag_v21_workshop_sample.city.json");
    let stream = shared_data().join("cityjson/3dbag_b2.city.jsonl");
    let mut runs = Vec::new();
    for jobs in ["1", "2"] {
        let out = tmp.path().join(format!("j{jobs}"));
        let o = run(&[
            "batch",
            city.to_str().unwrap(),
            stream.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--style",
            "a dutch brick house with a slate roof",
            "--format",
            "glb,cityjson",
            "--jobs",
            jobs,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let doc = std::fs::read(out.join("3dbag_v21_workshop_sample.city.json")).unwrap();
        let seq = std::fs::read(out.join("3dbag_b2.city.jsonl")).unwrap();
        runs.push((doc, seq, out));
    }
    assert!(runs[0].0 == runs[1].0 && runs[0].1 == runs[1].1, "CityJSON differs between --jobs 1 and 2");
    let (doc, seq, out) = &runs[0];
    assert_eq!(problems(std::str::from_utf8(doc).unwrap()), Vec::<String>::new());
    assert_eq!(seq_problems(std::str::from_utf8(seq).unwrap()), Vec::<String>::new());
    // Every building the report says was built is in its input's file, under its own id.
    let d: Value = serde_json::from_slice(doc).unwrap();
    let input = read_json(&city);
    let report: Vec<Value> = std::fs::read_to_string(out.join("report.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for l in report.iter().filter(|l| l["input"] == city.to_str().unwrap()) {
        let id = l["id"].as_str().unwrap();
        assert_eq!(l["state"], "ok");
        assert_eq!(l["cityjson"], out.join("3dbag_v21_workshop_sample.city.json").to_str().unwrap());
        assert!(semantic_counts(&d["CityObjects"][id]).contains_key("Window"), "{id}");
        let parent = input["CityObjects"][id]["parents"][0].as_str().unwrap();
        assert_eq!(d["CityObjects"][parent]["attributes"], input["CityObjects"][parent]["attributes"]);
    }
    assert_eq!(d["transform"]["translate"], input["transform"]["translate"], "the input's frame kept");
    // Every object's own geometries below LoD 3 (the buildings' LoD 0 footprints, the parts'
    // LoD 1.2, 1.3 and 2.2 solids) are there too, on the same points, their LoD as 2.0 text.
    let mut kept = 0;
    for (id, o) in input["CityObjects"].as_object().unwrap() {
        let had = o["geometry"].as_array().cloned().unwrap_or_default();
        let now: Vec<&Value> =
            d["CityObjects"][id]["geometry"].as_array().unwrap().iter().filter(|g| g["lod"] != "3").collect();
        assert_eq!(now.len(), had.len(), "{id}");
        for (n, h) in now.iter().zip(&had) {
            assert_eq!(n["lod"].as_str().unwrap().parse::<f64>().unwrap(), h["lod"].as_f64().unwrap(), "{id}");
            assert_eq!(boundary_points(&d, n), boundary_points(&input, h), "{id}");
            kept += 1;
        }
    }
    assert!(kept >= 12, "{kept} geometries kept");
    // The stream: one feature per building, in the input's order.
    let ids: Vec<String> = std::str::from_utf8(seq)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| serde_json::from_str::<Value>(l).unwrap()["id"].as_str().unwrap().to_string())
        .collect();
    let want: Vec<String> = std::fs::read_to_string(&stream)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| serde_json::from_str::<Value>(l).unwrap()["id"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(ids, want);
    // --resume with everything there skips all and keeps the files; with the stream's output
    // gone, its buildings are built again and it comes back the same.
    std::fs::remove_file(out.join("3dbag_b2.city.jsonl")).unwrap();
    let o = run(&[
        "batch",
        city.to_str().unwrap(),
        stream.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--style",
        "a dutch brick house with a slate roof",
        "--format",
        "glb,cityjson",
        "--resume",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("2 ok, 0 failed, 0 timed out, 3 skipped"), "{}", stdout(&o));
    assert_eq!(&std::fs::read(out.join("3dbag_b2.city.jsonl")).unwrap(), seq);
    assert_eq!(&std::fs::read(out.join("3dbag_v21_workshop_sample.city.json")).unwrap(), doc);
}

/// How many geometries below LoD 3 the objects of a CityJSON file or feature have.
fn lower_lods(d: &Value) -> usize {
    let objects = d["CityObjects"].as_object().unwrap().values();
    objects.flat_map(|o| o["geometry"].as_array().cloned().unwrap_or_default()).filter(|g| g["lod"] != "3").count()
}

/// Every CityJSON fixture (3D BAG 2.0 files and streams, v2.1 workshop, Den Haag, Zürich) and
/// every CityGML one (1.0–3.0, LoD 2–4) through `batch --format cityjson`: each file
/// cjval-clean, with its inputs' own geometries below LoD 3 kept beside the built LoD 3 (from
/// CityGML, a MultiSurface per LoD with the thematic surfaces as semantics).
#[test]
fn every_fixture_comes_out_cjval_clean_with_its_lower_lods() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = shared_data().join("cityjson");
    let mut inputs: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".city.json") || p.to_string_lossy().ends_with(".city.jsonl"))
        .collect();
    inputs.sort();
    assert!(inputs.len() >= 5, "{inputs:?}");
    let mut gml: Vec<_> =
        std::fs::read_dir(shared_data().join("citygml")).unwrap().map(|e| e.unwrap().path()).collect();
    gml.sort();
    assert!(gml.len() >= 5, "{gml:?}");
    inputs.extend(gml);
    let mut args = vec!["batch".to_string()];
    args.extend(inputs.iter().map(|p| p.to_string_lossy().into_owned()));
    let out = tmp.path().join("out");
    args.extend(["--out", out.to_str().unwrap(), "--style", "a brick house", "--format", "cityjson"].map(String::from));
    let o = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let mut lower = 0;
    for e in std::fs::read_dir(&out).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&p).unwrap();
        if name.ends_with(".city.jsonl") {
            assert_eq!(seq_problems(&text), Vec::<String>::new(), "{name}");
            for l in text.lines().skip(1) {
                lower += lower_lods(&serde_json::from_str(l).unwrap());
            }
        } else if name.ends_with(".city.json") {
            assert_eq!(problems(&text), Vec::<String>::new(), "{name}");
            lower += lower_lods(&serde_json::from_str(&text).unwrap());
        }
    }
    assert!(lower >= 50, "{lower} lower-LoD geometries kept");
    // The FZK house (CityGML 3.0, LoD 2): its LoD 2 walls and roofs beside the LoD 3.
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fzk_haus_lod2_citygml3.city.json")).unwrap()).unwrap();
    let lod2: Vec<&Value> = d["CityObjects"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|o| o["geometry"].as_array().into_iter().flatten())
        .filter(|g| g["lod"] == "2")
        .collect();
    assert_eq!(lod2.len(), 1);
    assert_eq!(lod2[0]["type"], "MultiSurface");
    let types: BTreeSet<&str> =
        lod2[0]["semantics"]["surfaces"].as_array().unwrap().iter().map(|s| s["type"].as_str().unwrap()).collect();
    assert!(types.is_superset(&BTreeSet::from(["WallSurface", "RoofSurface", "GroundSurface"])), "{types:?}");
}

/// The steps up to a raised door are a `BuildingInstallation` of function `stairs` in the LoD 3
/// output, a child of the building, and the file passes cjval.
#[test]
fn the_steps_up_to_a_raised_door_are_an_installation() {
    let tmp = tempfile::tempdir().unwrap();
    let shell = tmp.path().join("raised.obj");
    std::fs::write(&shell, RAISED_DOOR_HOUSE).unwrap();
    let recipe = tmp.path().join("r.proxy");
    std::fs::write(&recipe, "shell \"raised.obj\"\nstyle \"a georgian brick house\"\nface 4 = opening\n").unwrap();
    let out = tmp.path().join("raised.city.json");
    let o = run(&["build", recipe.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(problems(&text), Vec::<String>::new());
    let cj: Value = serde_json::from_str(&text).unwrap();
    let stairs: Vec<&Value> = cj["CityObjects"]
        .as_object()
        .unwrap()
        .values()
        .filter(|o| o["type"] == "BuildingInstallation" && o["attributes"]["function"] == "stairs")
        .collect();
    assert_eq!(stairs.len(), 1, "one flight: {}", cj["CityObjects"]);
    assert_eq!(stairs[0]["attributes"]["proxybuild_slot"], "face_004");
}

//! Issue 17: `proxybuild batch` over real cities: every building built as `build` builds it, a
//! report line each in input order, byte-identical outputs whatever `--jobs`, one bad building
//! reported while the rest go on, `--resume`.

mod common;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

use common::*;
use serde_json::Value;

fn report(dir: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(dir.join("report.jsonl")).unwrap();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// The outputs of a run: file name → bytes.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "glb"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect()
}

const STYLE: &str = "a dutch brick house with a slate roof";

#[test]
fn a_city_and_a_stream_build_every_building_the_same_whatever_the_jobs() {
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
            STYLE,
            "--jobs",
            jobs,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stdout(&o).contains("5 buildings: 5 ok, 0 failed"), "{}", stdout(&o));
        let lines = report(&out);
        // Input order: the city's three buildings (in the file's order), then the stream's two.
        let ids: Vec<&str> = lines.iter().map(|l| l["id"].as_str().unwrap()).collect();
        assert_eq!(ids.len(), 5);
        assert!(ids[3..].iter().all(|i| i.starts_with("NL.IMBAG.Pand.05031")), "{ids:?}");
        for l in &lines {
            assert_eq!(l["state"], "ok", "{l}");
            // Raw 3D BAG walls are cut into window and door cells (`partition auto`): many slots,
            // nearly all placed (a downpipe whose every candidate meets another is left out).
            let (slots, placed) = (l["slots"].as_u64().unwrap(), l["placed"].as_u64().unwrap());
            assert!(slots > 20 && placed * 50 >= slots * 49, "{l}");
            assert_eq!(l["ncr"], 1.0);
        }
        runs.push((lines, outputs(&out)));
    }
    let strip = |ls: &[Value]| -> Vec<Value> {
        ls.iter()
            .map(|l| {
                let mut l = l.clone();
                l.as_object_mut().unwrap().retain(|k, _| k != "ms" && k != "output");
                l
            })
            .collect()
    };
    assert_eq!(strip(&runs[0].0), strip(&runs[1].0), "the report is the same with 1 and 2 jobs");
    assert_eq!(runs[0].1.len(), 5);
    assert!(runs[0].1 == runs[1].1, "the GLBs are byte-identical with 1 and 2 jobs");

    // One building by `build`, with a recipe of the same name (the scene's name): the same bytes.
    let id = "NL.IMBAG.Pand.0503100000028341-0";
    let dir = tmp.path().join("one");
    std::fs::create_dir_all(&dir).unwrap();
    let recipe = dir.join(format!("{id}.proxy"));
    let text = format!(
        "shell \"{}\"\nobject \"{id}\"\nstyle \"{STYLE}\"\noutput \"{id}.glb\"\n",
        shared_data().join("cityjson/3dbag_b2.city.json").display()
    );
    std::fs::write(&recipe, text).unwrap();
    // Batch writes flat colours unless asked for textures; `build` bakes them unless told not to.
    let o = run(&["build", recipe.to_str().unwrap(), "--no-textures"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let built = std::fs::read(dir.join(format!("{id}.glb"))).unwrap();
    assert!(built == runs[0].1[&format!("{id}.glb")], "batch builds a building as `build --no-textures` does");
    let textured = tmp.path().join("textured");
    let o =
        run(&["batch", stream.to_str().unwrap(), "--out", textured.to_str().unwrap(), "--style", STYLE, "--textures"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["build", recipe.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let built = std::fs::read(dir.join(format!("{id}.glb"))).unwrap();
    assert!(built != runs[0].1[&format!("{id}.glb")], "build bakes textures");
    assert!(built == outputs(&textured)[&format!("{id}.glb")], "batch --textures builds a building as `build` does");
}

#[test]
fn a_bad_feature_is_reported_and_the_stream_goes_on_then_resume_skips_what_exists() {
    let tmp = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(shared_data().join("cityjson/denhaag_random_5.city.jsonl")).unwrap();
    let lines: Vec<&str> = src.lines().filter(|l| !l.trim().is_empty()).collect();
    let bad_index = r#"{"type":"CityJSONFeature","CityObjects":{"x":{"type":"Building","geometry":[{"type":"MultiSurface","lod":"2","boundaries":[[[0,1,2]]]}]}},"vertices":[[0,0,0]]}"#;
    // Header, two good features, a feature with a vertex index out of range, a line that is not
    // JSON, the other features.
    let mut stream = vec![lines[0], lines[1], lines[2], bad_index, "{not json"];
    stream.extend(&lines[3..]);
    let stream = stream.join("\n") + "\n";
    let out = tmp.path().join("out");
    let batch = |extra: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_proxybuild"));
        c.args(["batch", "-", "--out", out.to_str().unwrap(), "--style", "a house", "--jobs", "2"]).args(extra);
        let mut child = c.stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        child.stdin.take().unwrap().write_all(stream.as_bytes()).unwrap();
        child.wait_with_output().unwrap()
    };
    let o = batch(&[]);
    assert_eq!(o.status.code(), Some(1), "some failed: exit 1; {}", stderr(&o));
    let r = report(&out);
    let failed: Vec<&Value> = r.iter().filter(|l| l["state"] == "failed").collect();
    assert_eq!(failed.len(), 2, "{r:?}");
    // The stream's line numbers: the header is line 1, the bad features lines 4 and 5.
    assert!(failed[0]["error"].as_str().unwrap().contains("-:4:"), "{}", failed[0]);
    assert!(failed[0]["error"].as_str().unwrap().contains("out of range"), "{}", failed[0]);
    assert!(failed[1]["error"].as_str().unwrap().contains("-:5:"), "{}", failed[1]);
    let ok: Vec<&Value> = r.iter().filter(|l| l["state"] == "ok").collect();
    assert!(ok.len() >= 5, "the buildings after the bad lines are built too: {r:?}");
    assert!(stderr(&o).contains("out of range"), "the failure is logged: {}", stderr(&o));

    // Resume: the outputs that exist are skipped; a removed one is built again, and so is one
    // cut short (a power cut before the batch's final flush leaves a renamed GLB short).
    let again = ok[0]["output"].as_str().unwrap().to_string();
    std::fs::remove_file(&again).unwrap();
    let short = ok[1]["output"].as_str().unwrap().to_string();
    let whole = std::fs::read(&short).unwrap();
    std::fs::write(&short, &whole[..whole.len() / 2]).unwrap();
    let o = batch(&["--resume"]);
    assert_eq!(o.status.code(), Some(1));
    let r = report(&out);
    let state = |p: &str| r.iter().find(|l| l["output"].as_str() == Some(p)).map(|l| l["state"].clone());
    assert_eq!(state(&again), Some("ok".into()));
    assert_eq!(state(&short), Some("ok".into()), "a short GLB is built again");
    assert_eq!(r.iter().filter(|l| l["state"] == "skipped").count(), ok.len() - 2);
    assert!(Path::new(&again).is_file());
    assert_eq!(std::fs::read(&short).unwrap(), whole, "the rebuilt GLB is the whole one");
}

#[test]
fn a_template_recipe_applies_to_every_building() {
    let tmp = tempfile::tempdir().unwrap();
    let template = tmp.path().join("t.proxy");
    std::fs::write(
        &template,
        "shell \"nowhere.obj\"\nobject \"x\"\nstyle \"a modern house\"\noutput \"x.glb\"\npartition off\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let city = shared_data().join("cityjson/3dbag_b2.city.json");
    let o =
        run(&["batch", city.to_str().unwrap(), "--out", out.to_str().unwrap(), "--recipe", template.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report(&out);
    assert_eq!(r.len(), 2);
    for l in &r {
        assert_eq!(l["state"], "ok", "{l}");
        // `partition off`: the raw walls stay whole, so the slots are the shell's own few faces.
        assert!(l["slots"].as_u64().unwrap() < 100, "{l}");
    }
    // Neither a style nor a template: a usage error.
    let o = run(&["batch", city.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--style"), "{}", stderr(&o));
}

/// `--style-by`: the shipped 3D BAG rules give each building its style from its `Building`'s
/// attributes (the parts have none of their own): the workshop sample's buildings are of 1980,
/// two with slanted roofs, one flat; Zürich's have no such attributes and get the default.
#[test]
fn style_rules_map_a_buildings_attributes_to_its_style() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let rules = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/bag_styles.toml");
    let bag = shared_data().join("cityjson/3dbag_v21_workshop_sample.city.json");
    let o =
        run(&["batch", bag.to_str().unwrap(), "--out", out.to_str().unwrap(), "--style-by", rules.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let styles: BTreeMap<String, String> = report(&out)
        .iter()
        .map(|l| (l["id"].as_str().unwrap().to_string(), l["style"].as_str().unwrap().to_string()))
        .collect();
    let modern = "a modern house with large windows";
    assert_eq!(styles["NL.IMBAG.Pand.0518100000285075-0"], format!("{modern}, with a tiled roof"));
    assert_eq!(styles["NL.IMBAG.Pand.0518100000346770-0"], format!("{modern}, with a tiled roof"));
    assert_eq!(styles["NL.IMBAG.Pand.0518100000269458-0"], modern, "a flat roof adds nothing");
    // A bad rules file: exit 2 naming it.
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[[rule]]\nattribute = \"x\"\nstyle = \"y\"\n").unwrap();
    let o = run(&["batch", bag.to_str().unwrap(), "--out", out.to_str().unwrap(), "--style-by", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml: rule 1"), "{}", stderr(&o));
}

#[test]
fn bench_batch_builds_a_generated_tile_and_reports_every_stage() {
    let o = run(&["bench", "--batch", "--buildings", "12", "--reps", "1", "--jobs", "2", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(r["tile"].as_str().unwrap().contains("12 buildings"), "{r}");
    for key in ["jobs_2", "jobs_1"] {
        let run = &r["runs"][key];
        assert_eq!(run["buildings"], 12, "{run}");
        assert_eq!(run["ok"], 12, "every generated building builds: {run}");
        assert!(run["buildings_per_s"].as_f64().unwrap() > 0.0);
        assert!(run["glb_mb"].as_f64().unwrap() > 0.0 && run["cityjson_mb"].as_f64().unwrap() > 0.0, "{run}");
        let stages = run["stage_ms_per_building"].as_object().unwrap();
        for stage in ["read", "partition", "graph", "predict", "attributes", "build", "glb", "write", "cityjson"] {
            assert!(stages.get(stage).and_then(Value::as_f64).is_some(), "{stage} in {run}");
        }
    }
    assert!(r["speedup"].as_f64().unwrap() > 0.0);
}

#[test]
fn style_rules_read_a_citygml_buildings_own_attributes() {
    // Munich's LoD2 buildings say their function (`bldg:function` 1001, 1002, 1610) and carry
    // generic attributes such as `HoeheDach` (a number written as text).
    let tmp = tempfile::tempdir().unwrap();
    let rules = tmp.path().join("rules.toml");
    std::fs::write(
        &rules,
        "default = \"a plain house\"\n[[rule]]\nattribute = \"function\"\nin = [\"1001\"]\nstyle = \"a dwelling\"\n[[rule]]\nattribute = \"HoeheDach\"\nfrom = 0\nbelow = 10000\nstyle = \"with a measured roof\"\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let gml = shared_data().join("citygml/munich_lod2_4424_5482_citygml1.gml");
    let o = run(&[
        "batch",
        gml.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--style-by",
        rules.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    let lines = report(&out);
    assert_eq!(lines.len(), 111, "{}", stderr(&o));
    let with_roof = lines.iter().filter(|l| l["rules"].as_array().unwrap().iter().any(|r| r == 2)).count();
    assert!(with_roof > 100, "the generic attribute is read for (almost) every building: {with_roof}");
    let styles: std::collections::BTreeSet<&str> = lines.iter().map(|l| l["style"].as_str().unwrap()).collect();
    assert!(styles.len() >= 2, "the function tells buildings apart: {styles:?}");
}

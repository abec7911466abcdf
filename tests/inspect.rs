//! End-to-end: `proxybuild inspect` on the real shells in ../shared/data and on generated files.

mod common;

use common::*;
use serde_json::Value;

/// Surfaces of each CityObject at its highest 3D LoD (≥ 1), counted straight from the JSON.
fn surfaces_per_object(doc: &Value, out: &mut Vec<(String, usize)>) {
    fn count(b: &Value, depth: usize) -> usize {
        if depth == 2 { 1 } else { b.as_array().map_or(0, |a| a.iter().map(|x| count(x, depth - 1)).sum()) }
    }
    for (id, o) in doc["CityObjects"].as_object().unwrap() {
        let Some(geoms) = o["geometry"].as_array() else { continue };
        let lod = |g: &Value| match &g["lod"] {
            Value::String(s) => s.parse::<f64>().unwrap(),
            v => v.as_f64().unwrap(),
        };
        let best = geoms.iter().filter(|g| lod(g) >= 1.0).max_by(|a, b| lod(a).total_cmp(&lod(b)));
        let Some(g) = best else { continue };
        let depth = match g["type"].as_str().unwrap() {
            "MultiSurface" | "CompositeSurface" => 3,
            "Solid" => 4,
            _ => 5,
        };
        out.push((id.clone(), count(&g["boundaries"], depth)));
    }
}

fn expected_surfaces(path: &std::path::Path) -> Vec<(String, usize)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    if path.to_string_lossy().ends_with(".jsonl") {
        for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
            surfaces_per_object(&serde_json::from_str(line).unwrap(), &mut out);
        }
    } else {
        surfaces_per_object(&serde_json::from_str(&text).unwrap(), &mut out);
    }
    out
}

#[test]
fn every_cityjson_fixture_loads_with_all_its_surfaces() {
    let dir = shared_data().join("cityjson");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 6);
    for f in files {
        let report = inspect_json(&f, &[]);
        let expected = expected_surfaces(&f);
        let shells = report["shells"].as_array().unwrap();
        assert_eq!(shells.len(), expected.len(), "{}: one shell per object with 3D geometry", f.display());
        for (sh, (id, n)) in shells.iter().zip(&expected) {
            assert_eq!(sh["object"].as_str().unwrap(), id, "{}", f.display());
            let faces = sh["counts"]["faces"].as_u64().unwrap() as usize;
            let dropped = sh["counts"]["dropped_faces"].as_u64().unwrap() as usize;
            let merged = sh["counts"]["merged_triangles"].as_u64().unwrap() as usize;
            assert_eq!(
                faces + dropped + merged,
                *n,
                "{} object {id}: faces + dropped + merged = surfaces",
                f.display()
            );
            assert_eq!(sh["dropped"].as_array().unwrap().len(), dropped);
            // Every face remembers its object, its surface index and its semantic label.
            for face in sh["faces"].as_array().unwrap() {
                assert_eq!(face["source"]["object"].as_str(), Some(id.as_str()));
                assert!(face["source"]["surface"].as_u64().unwrap() < *n as u64);
            }
        }
    }
}

#[test]
fn cityjson_labels_and_lod_selection() {
    let f = shared_data().join("cityjson/3dbag_multi_lod_10buildings.city.json");
    let r = inspect_json(&f, &[]);
    let labels: std::collections::BTreeSet<String> = r["shells"][0]["faces"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|x| x["source"]["label"].as_str().map(str::to_string))
        .collect();
    assert_eq!(labels.into_iter().collect::<Vec<_>>(), vec!["GroundSurface", "RoofSurface", "WallSurface"]);
    // LoD 1.2 is a block model: fewer faces than LoD 2.2, and no semantics in this file.
    let r12 = inspect_json(&f, &["--lod", "1.2"]);
    let n22: u64 = r["shells"].as_array().unwrap().iter().map(|s| s["counts"]["faces"].as_u64().unwrap()).sum();
    let n12: u64 = r12["shells"].as_array().unwrap().iter().map(|s| s["counts"]["faces"].as_u64().unwrap()).sum();
    assert!(n12 < n22, "{n12} < {n22}");
    assert!(r12["shells"][0]["faces"][0]["source"]["label"].is_null());
}

#[test]
fn cityjsonseq_equals_its_cityjson_twin() {
    let a = inspect_json(&shared_data().join("cityjson/3dbag_b2.city.json"), &[]);
    let b = inspect_json(&shared_data().join("cityjson/3dbag_b2.city.jsonl"), &[]);
    let by_object = |r: &Value| {
        let mut v: Vec<(String, Value)> = r["shells"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| (s["object"].as_str().unwrap().to_string(), s["counts"].clone()))
            .collect();
        v.sort_by(|x, y| x.0.cmp(&y.0));
        v
    };
    assert_eq!(by_object(&a), by_object(&b));
}

#[test]
fn object_selection_and_coordinates() {
    let f = shared_data().join("cityjson/3dbag_b2.city.json");
    let r = inspect_json(&f, &["--object", "NL.IMBAG.Pand.0503100000031927-0"]);
    let shells = r["shells"].as_array().unwrap();
    assert_eq!(shells.len(), 1);
    let sh = &shells[0];
    // Local frame: ground at z = 0, origin inside the footprint; the world placement is kept.
    assert_eq!(sh["bbox"][0][2].as_f64().unwrap(), 0.0);
    assert!(sh["bbox"][0][0].as_f64().unwrap() < 0.0 && sh["bbox"][1][0].as_f64().unwrap() > 0.0);
    let origin = sh["origin"].as_array().unwrap();
    assert!(origin[0].as_f64().unwrap() > 84_990.0 && origin[1].as_f64().unwrap() > 446_500.0);
    // A typo gets a suggestion and exit 2.
    let o = run(&["inspect", f.to_str().unwrap(), "--object", "NL.IMBAG.Pand.0503100000031927-9"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("did you mean 'NL.IMBAG.Pand.0503100000031927-0'"), "{}", stderr(&o));
}

#[test]
fn the_obj_soup_welds_into_one_connected_shell() {
    let f = shared_data().join("obj/city3d_001_result.obj");
    let r = inspect_json(&f, &[]);
    let shells = r["shells"].as_array().unwrap();
    assert_eq!(shells.len(), 1);
    let c = &shells[0]["counts"];
    let merged = c["merged_triangles"].as_u64().unwrap();
    assert_eq!(c["faces"].as_u64().unwrap() + c["dropped_faces"].as_u64().unwrap() + merged, 608);
    assert_eq!(merged, 0, "a polygon soup of n-gons is not a triangulated shell: its few triangles are its own");
    assert_eq!(c["components"].as_u64().unwrap(), 1);
    // Welding turned a soup (no shared indices) into a mostly closed surface.
    assert!(c["vertices"].as_u64().unwrap() < 1000);
    assert!(c["boundary_edges"].as_u64().unwrap() < 10);
    // Every dropped face is named with a reason.
    for d in shells[0]["dropped"].as_array().unwrap() {
        assert!(d["reason"].as_str().unwrap().len() > 3);
        assert!(d["input_index"].as_u64().unwrap() < 608);
    }
    // Human output says the same.
    let o = run(&["inspect", f.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(stdout(&o).contains(&format!("faces {:>6}", c["faces"].as_u64().unwrap())), "{}", stdout(&o));
}

#[test]
fn json_report_has_the_documented_shape() {
    let f = shared_data().join("cityjson/denhaag_random_5.city.jsonl");
    let r = inspect_json(&f, &[]);
    let sh = &r["shells"][0];
    for k in ["object", "origin", "bbox", "weld_tolerance", "counts", "dropped", "faces", "edges"] {
        assert!(!sh[k].is_null() || k == "object", "missing {k}");
    }
    let face = &sh["faces"][0];
    for k in [
        "id",
        "vertex_count",
        "holes",
        "area",
        "normal",
        "centre",
        "width_u",
        "height_v",
        "planarity",
        "edges",
        "source",
    ] {
        assert!(!face[k].is_null(), "face misses {k}");
    }
    let edge = &sh["edges"][0];
    for k in ["id", "v", "length", "faces", "boundary", "non_manifold", "wire"] {
        assert!(!edge[k].is_null(), "edge misses {k}");
    }
    // Ids are positions; edges' faces list each face that lists the edge.
    let faces = sh["faces"].as_array().unwrap();
    let edges = sh["edges"].as_array().unwrap();
    for (i, f) in faces.iter().enumerate() {
        assert_eq!(f["id"].as_u64().unwrap() as usize, i);
        for e in f["edges"].as_array().unwrap() {
            let e = &edges[e.as_u64().unwrap() as usize];
            assert!(e["faces"].as_array().unwrap().iter().any(|x| x.as_u64().unwrap() as usize == i));
        }
    }
    // Same input, same bytes.
    let again = run(&["inspect", f.to_str().unwrap(), "--json"]);
    let first = run(&["inspect", f.to_str().unwrap(), "--json"]);
    assert_eq!(again.stdout, first.stdout);
}

#[test]
fn glb_triangles_become_polygons_in_z_up() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("box.glb");
    // A 4 (x) × 3 (y, up) × 2 (z) box, placed by its node 10 m along glTF's −Z.
    write_glb(&f, &[("block", [0.0, 0.0, -10.0], box_triangles([4.0, 3.0, 2.0]))]);
    let r = inspect_json(&f, &[]);
    let sh = &r["shells"][0];
    assert_eq!(sh["counts"]["faces"], 6);
    assert_eq!(sh["counts"]["edges"], 12);
    assert_eq!(sh["counts"]["boundary_edges"], 0);
    // Z up: the glTF height (y = 3) is the local z extent; glTF −Z is world +Y.
    assert_eq!(sh["bbox"][1][2].as_f64().unwrap(), 3.0);
    let origin = sh["origin"].as_array().unwrap();
    assert!((origin[1].as_f64().unwrap() - 9.0).abs() < 1e-6, "{origin:?}");
    let areas: Vec<f64> = sh["faces"].as_array().unwrap().iter().map(|f| f["area"].as_f64().unwrap()).collect();
    let total: f64 = areas.iter().sum();
    assert!((total - 2.0 * (12.0 + 8.0 + 6.0)).abs() < 1e-4, "{areas:?}");
    for face in sh["faces"].as_array().unwrap() {
        assert_eq!(face["vertex_count"], 4);
        assert_eq!(face["source"]["object"], "block");
    }
}

#[test]
fn gltf_with_an_external_buffer() {
    let dir = tempfile::tempdir().unwrap();
    let glb_path = dir.path().join("b.glb");
    write_glb(
        &glb_path,
        &[("a", [0.0; 3], box_triangles([2.0, 2.0, 2.0])), ("b", [5.0, 0.0, 0.0], box_triangles([1.0, 1.0, 1.0]))],
    );
    // Split the GLB into .gltf JSON + .bin, as exporters write it.
    let bytes = std::fs::read(&glb_path).unwrap();
    let glb = gltf::binary::Glb::from_slice(&bytes).unwrap();
    let mut doc: Value = serde_json::from_slice(&glb.json).unwrap();
    doc["buffers"][0]["uri"] = Value::from("b.bin");
    std::fs::write(dir.path().join("b.bin"), glb.bin.unwrap()).unwrap();
    let gltf_path = dir.path().join("b.gltf");
    std::fs::write(&gltf_path, serde_json::to_vec(&doc).unwrap()).unwrap();
    // Two separate boxes, each a whole building (walls and a roof of its own): two shells.
    let r = inspect_json(&gltf_path, &[]);
    let shells = r["shells"].as_array().unwrap();
    assert_eq!(shells.len(), 2);
    assert_eq!((shells[0]["object"].as_str(), shells[1]["object"].as_str()), (Some("a"), Some("b")));
    assert!(shells.iter().all(|s| s["counts"]["faces"] == 6 && s["counts"]["components"] == 1));
    // --object keeps one node.
    let r = inspect_json(&gltf_path, &["--object", "b"]);
    assert_eq!(r["shells"][0]["counts"]["faces"], 6);
    // A missing .bin is a clear error.
    std::fs::remove_file(dir.path().join("b.bin")).unwrap();
    let o = run(&["inspect", gltf_path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("b.gltf: malformed glTF: buffer 0: URI 'b.bin'"), "{}", stderr(&o));
}

/// A city exported as one glTF (a node per building) reads as one shell per node; a building
/// exported in parts (its walls in one node, its roof in another) reads as one shell.
#[test]
fn a_gltf_city_is_a_shell_per_building_and_a_building_in_parts_is_one() {
    let dir = tempfile::tempdir().unwrap();
    let city = dir.path().join("city.glb");
    let nodes: Vec<GlbNode> = (0..5)
        .map(|k| {
            let name: &'static str = ["b0", "b1", "b2", "b3", "b4"][k];
            (name, [k as f32 * 12.0, 0.0, 0.0], box_triangles([8.0, 6.0 + k as f32, 9.0]))
        })
        .collect();
    write_glb(&city, &nodes);
    let r = inspect_json(&city, &[]);
    let shells = r["shells"].as_array().unwrap();
    assert_eq!(shells.len(), 5);
    for (k, s) in shells.iter().enumerate() {
        assert_eq!(s["object"], format!("b{k}"));
        assert_eq!(s["counts"]["faces"], 6);
        assert!((s["bbox"][1][2].as_f64().unwrap() - (6.0 + k as f64)).abs() < 1e-6, "heights stay per building");
    }
    let one = inspect_json(&city, &["--object", "b3"]);
    assert_eq!(one["shells"].as_array().unwrap().len(), 1);
    assert_eq!(one["shells"][0]["object"], "b3");
    // Parts: the box's four walls (glTF Y up: normals with no y) in one node, the bottom and the
    // top in another; neither is a building by itself.
    let tris = box_triangles([8.0, 6.0, 9.0]);
    let normal_y = |t: &[[f32; 3]; 3]| {
        let (a, b) = (
            [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]],
            [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]],
        );
        a[2] * b[0] - a[0] * b[2]
    };
    let walls: Vec<_> = tris.iter().copied().filter(|t| normal_y(t).abs() < 1e-6).collect();
    let caps: Vec<_> = tris.iter().copied().filter(|t| normal_y(t).abs() >= 1e-6).collect();
    assert_eq!((walls.len(), caps.len()), (8, 4));
    let parts = dir.path().join("parts.glb");
    write_glb(&parts, &[("walls", [0.0; 3], walls), ("roof and ground", [0.0; 3], caps)]);
    let r = inspect_json(&parts, &[]);
    let shells = r["shells"].as_array().unwrap();
    assert_eq!(shells.len(), 1);
    assert_eq!(shells[0]["object"], "parts");
    assert_eq!(shells[0]["counts"]["faces"], 6);
    assert_eq!(shells[0]["counts"]["boundary_edges"], 0);
}

/// A shell from a repository is untrusted: its buffer URIs may not leave its folder.
#[test]
fn gltf_buffers_outside_the_folder_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let inner = dir.path().join("shells");
    std::fs::create_dir(&inner).unwrap();
    let glb_path = inner.join("b.glb");
    write_glb(&glb_path, &[("a", [0.0; 3], box_triangles([2.0, 2.0, 2.0]))]);
    let bytes = std::fs::read(&glb_path).unwrap();
    let glb = gltf::binary::Glb::from_slice(&bytes).unwrap();
    let bin = glb.bin.unwrap().into_owned();
    let doc: Value = serde_json::from_slice(&glb.json).unwrap();
    std::fs::write(dir.path().join("secret.bin"), &bin).unwrap();
    std::fs::write(inner.join("ok.bin"), &bin).unwrap();
    let write = |uri: &str| {
        let mut d = doc.clone();
        d["buffers"][0]["uri"] = Value::from(uri);
        let p = inner.join("t.gltf");
        std::fs::write(&p, serde_json::to_vec(&d).unwrap()).unwrap();
        run(&["inspect", p.to_str().unwrap()])
    };
    let secret = dir.path().join("secret.bin");
    for (uri, msg) in [
        ("../secret.bin", "leads outside"),
        ("..%2Fsecret.bin", "leads outside"),
        (secret.to_str().unwrap(), "absolute"),
        (&format!("file://{}", secret.display()), "scheme"),
    ] {
        let o = write(uri);
        assert_eq!(o.status.code(), Some(2), "{uri}");
        assert!(stderr(&o).contains(msg), "{uri}: {}", stderr(&o));
    }
    assert!(write("ok.bin").status.success());
    use base64::Engine as _;
    let data =
        format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(&bin));
    let o = write(&data);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn real_tjunctions_are_split() {
    // Zürich LoD2 parts are pre-partitioned: some walls meet neighbours in T-junctions.
    let r = inspect_json(&shared_data().join("cityjson/zurich_subset_lod2.city.json"), &[]);
    let shells = r["shells"].as_array().unwrap();
    let splits: u64 = shells.iter().map(|s| s["counts"]["tjunction_splits"].as_u64().unwrap()).sum();
    assert!(splits > 0);
    // Incidence is consistent in a split shell: every face an edge lists lists the edge back.
    let sh = shells.iter().find(|s| s["counts"]["tjunction_splits"].as_u64().unwrap() > 0).unwrap();
    let obj = sh["object"].as_str().unwrap();
    let one = inspect_json(&shared_data().join("cityjson/zurich_subset_lod2.city.json"), &["--object", obj]);
    let edges = one["shells"][0]["edges"].as_array().unwrap();
    let faces = one["shells"][0]["faces"].as_array().unwrap();
    for (i, e) in edges.iter().enumerate() {
        for f in e["faces"].as_array().unwrap() {
            let fe = faces[f.as_u64().unwrap() as usize]["edges"].as_array().unwrap();
            assert!(fe.iter().any(|x| x.as_u64().unwrap() as usize == i));
        }
    }
    assert!(sh["counts"]["adjacencies"].as_u64().unwrap() > 0);
}

/// Issue 41: a city glTF of terraced buildings (a node each, touching their neighbours) reads
/// as one shell per building, never two merged into one; a building whose roofs are a node of
/// their own gets them back, named by the building.
#[test]
fn a_gltf_city_keeps_every_building_where_they_touch_and_parts_join_their_own() {
    let dir = tempfile::tempdir().unwrap();
    let src = shared_data().join("cityjson/zurich_subset_lod2.city.json");
    let nodes = cityjson_glb_nodes(&src, "2", GlbSplit::Buildings, false);
    assert!(nodes.len() >= 40, "{}", nodes.len());
    let glb = |name: &str, nodes: &[(String, Vec<[[f32; 3]; 3]>)]| {
        let f = dir.path().join(name);
        let n: Vec<GlbNode> = nodes.iter().map(|(id, t)| (id.as_str(), [0.0; 3], t.clone())).collect();
        write_glb(&f, &n);
        f
    };
    let city = glb("city.glb", &nodes);
    let o = run(&["-v", "inspect", city.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let shells = r["shells"].as_array().unwrap();
    let names: Vec<&str> = shells.iter().map(|s| s["object"].as_str().unwrap()).collect();
    let wanted: Vec<&str> = nodes.iter().map(|(id, _)| id.as_str()).collect();
    assert_eq!(names, wanted, "a shell a building, in the file's order");
    // Upright: glTF's Y stays up (no building of the old town is over 60 m tall).
    for s in shells {
        let h = s["bbox"][1][2].as_f64().unwrap() - s["bbox"][0][2].as_f64().unwrap();
        assert!(h > 2.0 && h < 60.0, "{}: {h} m tall", s["object"]);
    }
    // The same city with each building's roofs in a node of their own: the roofs join their
    // building (the one they overlap most), never a neighbour, and the log says so.
    let apart = cityjson_glb_nodes(&src, "2", GlbSplit::RoofsApart, false);
    assert!(apart.len() > nodes.len() + 30, "most buildings have roofs: {}", apart.len());
    let parts = glb("parts.glb", &apart);
    let o = run(&["-v", "inspect", parts.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r2: Value = serde_json::from_slice(&o.stdout).unwrap();
    let shells2 = r2["shells"].as_array().unwrap();
    let names2: Vec<&str> = shells2.iter().map(|s| s["object"].as_str().unwrap()).collect();
    assert_eq!(names2, wanted, "the roofs joined their buildings");
    for (a, b) in shells.iter().zip(shells2) {
        assert_eq!(a["counts"]["faces"], b["counts"]["faces"], "{}: its own roofs, no one else's", a["object"]);
    }
    let log = stderr(&o);
    assert!(
        log.contains(&format!("{} of {} nodes are parts of a building", apart.len() - nodes.len(), apart.len())),
        "{log}"
    );
    assert!(log.contains(&format!("'{} roof' → '{}'", wanted[0], wanted[0])), "{log}");
    // A row whose buildings are far from a house's proportions, each touching the next: a tower
    // (its roof 4% of its area), a low hall (its walls 7%), a house. Each stays itself.
    let row = dir.path().join("row.glb");
    write_glb(
        &row,
        &[
            ("tower", [0.0, 0.0, 0.0], box_triangles([6.0, 40.0, 6.0])),
            ("hall", [6.0, 0.0, 0.0], box_triangles([100.0, 4.0, 100.0])),
            ("house", [106.0, 0.0, 0.0], box_triangles([8.0, 9.0, 10.0])),
        ],
    );
    let r = inspect_json(&row, &[]);
    let names: Vec<&str> = r["shells"].as_array().unwrap().iter().map(|s| s["object"].as_str().unwrap()).collect();
    assert_eq!(names, ["tower", "hall", "house"]);
}

/// Issue 41: a glTF whose content is drawn Z up (against glTF's Y-up rule, as GIS exports do)
/// reads upright: `up auto` finds it from the shape, and `--up z` / `up z` say it; a glTF drawn
/// Y up as the rule says stays as it is.
#[test]
fn a_gltf_drawn_z_up_reads_upright_by_detection_and_by_up_z() {
    let dir = tempfile::tempdir().unwrap();
    let src = shared_data().join("cityjson/3dbag_b2.city.json");
    let height = |f: &std::path::Path, extra: &[&str]| -> f64 {
        let r = inspect_json(f, extra);
        let s = &r["shells"][0];
        s["bbox"][1][2].as_f64().unwrap() - s["bbox"][0][2].as_f64().unwrap()
    };
    let write = |name: &str, z_up: bool| {
        let nodes = cityjson_glb_nodes(&src, "2.2", GlbSplit::Buildings, z_up);
        let n: Vec<GlbNode> = nodes.iter().take(1).map(|(id, t)| (id.as_str(), [0.0; 3], t.clone())).collect();
        let f = dir.path().join(name);
        write_glb(&f, &n);
        f
    };
    let (y, z) = (write("y_up.glb", false), write("z_up.glb", true));
    let upright = height(&y, &[]);
    assert!(upright > 4.0 && upright < 20.0, "{upright}");
    assert!((height(&y, &["--up", "y"]) - upright).abs() < 1e-3);
    assert!((height(&z, &[]) - upright).abs() < 1e-3, "detected Z up");
    assert!((height(&z, &["--up", "z"]) - upright).abs() < 1e-3, "--up z");
    assert!((height(&z, &["--up", "y"]) - upright).abs() > 1.0, "--up y turns it as glTF says: on its side");
    // In a recipe: an info diagnostic says it was read as drawn; `up z` says it and is silent.
    for (up, said) in [("", true), ("up z\n", false)] {
        let recipe = dir.path().join("z.proxy");
        std::fs::write(&recipe, format!("shell \"z_up.glb\"\n{up}style \"a dutch brick house\"\noutput \"z.glb\"\n"))
            .unwrap();
        let o = run(&["build", recipe.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            stderr(&o).contains("info[up-axis]: the file says Y is up (glTF), but its shape says Z"),
            said,
            "{}",
            stderr(&o)
        );
    }
}

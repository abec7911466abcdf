//! End-to-end: `proxybuild build` turns a recipe into a GLB that the Khronos validator accepts,
//! whose nodes say what made them; every active slot is placed, fell back or is reported; the
//! hard constraints keep components from colliding; a user's glTF asset can be retrieved.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Khronos validator (npm `gltf-validator`, installed by `.ci/run` under tools/).
fn validate(files: &[&Path]) -> Vec<Value> {
    let tool = root().join("tools/gltf-validator");
    {
        // Installed from the lock file on first use (`.ci/run` installs it beforehand too).
        static INSTALL: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = INSTALL.lock().unwrap_or_else(|e| e.into_inner());
        if !tool.join("node_modules/gltf-validator").is_dir() {
            let ok = Command::new("npm")
                .args(["ci", "--no-audit", "--no-fund", "--prefix"])
                .arg(&tool)
                .status()
                .is_ok_and(|s| s.success());
            assert!(ok, "`npm ci --prefix tools/gltf-validator` failed: the tests need Node.js and npm");
        }
    }
    let o = Command::new("node").arg(tool.join("validate.mjs")).args(files).output().expect("node runs");
    String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).expect("validator JSON")).collect()
}

fn build_json(args: &[&str]) -> Value {
    let mut a = vec!["build"];
    a.extend_from_slice(args);
    a.push("--json");
    let o = run(&a);
    assert!(o.status.success(), "build failed: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn recipe(dir: &Path, shell: &Path, body: &str) -> PathBuf {
    let p = dir.join("r.proxy");
    std::fs::write(&p, format!("shell \"{}\"\n{body}", shell.display())).unwrap();
    p
}

#[test]
fn examples_build_valid_structured_glb() {
    let dir = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for name in ["timber_house", "modern_block", "bag_house"] {
        let out = dir.path().join(format!("{name}.glb"));
        let r =
            build_json(&[root().join(format!("examples/{name}.proxy")).to_str().unwrap(), "-o", out.to_str().unwrap()]);
        // No silent failure: every slot has a state; the infeasible ones are reported.
        let slots = r["slots"].as_array().unwrap();
        assert!(slots.len() > 100, "{name}: {} slots", slots.len());
        for s in slots {
            let state = s["state"].as_str().unwrap();
            assert!(["placed", "fallback", "infeasible"].contains(&state));
            assert_eq!(s["asset"].is_null(), state == "infeasible", "{s}");
        }
        let infeasible = slots.iter().filter(|s| s["state"] == "infeasible").count();
        let reported = r["diagnostics"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| ["collision", "infeasible-slot", "floating-component"].contains(&d["code"].as_str().unwrap()))
            .count();
        assert_eq!(infeasible, reported, "{name}: every infeasible slot has a diagnostic");
        assert!(infeasible * 20 < slots.len(), "{name}: {infeasible} of {} infeasible", slots.len());
        assert_eq!(r["ncr"].as_f64(), Some(1.0), "{name}: collisions {:?}", r["colliding"]);
        for stage in ["load", "graph", "predict", "attributes", "retrieve", "place", "verify", "write", "total"] {
            assert!(r["timings_ms"][stage].as_f64().is_some(), "{stage}");
        }
        outs.push(out);
    }
    let paths: Vec<&Path> = outs.iter().map(PathBuf::as_path).collect();
    for v in validate(&paths) {
        assert_eq!(v["errors"], 0, "{v}");
        assert_eq!(v["warnings"], 0, "{v}");
    }

    // The structure: building → role groups → named components with extras.
    let (doc, _, _) = gltf::import(&outs[0]).unwrap();
    let scene = doc.default_scene().unwrap();
    let building = scene.nodes().next().unwrap();
    let (_, r, _) = building.transform().decomposed();
    assert!((r[0] + std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6, "Z-up turned Y-up at the root: {r:?}");
    let groups: Vec<String> = building.children().map(|g| g.name().unwrap().to_string()).collect();
    for g in ["empty_wall", "window", "beam", "diagonal_brace", "sloped_roof"] {
        assert!(groups.contains(&g.to_string()), "{groups:?}");
    }
    let windows = building.children().find(|g| g.name() == Some("window")).unwrap();
    let w = windows.children().next().unwrap();
    assert!(w.name().unwrap().starts_with("face_") && w.name().unwrap().ends_with("_window"), "{:?}", w.name());
    let ex: Value = serde_json::from_str(w.extras().as_ref().unwrap().get()).unwrap();
    for k in ["slot", "role", "role_prob", "asset", "score", "phi_text", "phi_geom", "phi_param", "theta_i", "fallback"]
    {
        assert!(!ex[k].is_null(), "extras lack {k}: {ex}");
    }
    assert_eq!(ex["role"], "window");
    let s = ex["score"].as_f64().unwrap();
    assert!(s > 0.0 && s <= 1.0);
    // Repeated windows share one mesh.
    let meshes: std::collections::BTreeSet<usize> =
        windows.children().filter_map(|n| n.mesh().map(|m| m.index())).collect();
    assert!(
        meshes.len() * 2 < windows.children().count(),
        "{} meshes for {} windows",
        meshes.len(),
        windows.children().count()
    );
    // PBR materials by name.
    let names: Vec<&str> = doc.materials().filter_map(|m| m.name()).collect();
    assert!(names.contains(&"glass_leaded") && names.contains(&"timber_dark"), "{names:?}");
}

/// Issue 15: a real LoD3 house read straight from CityGML 3.0 (as `examples/fzk_lod3.proxy`): its
/// 11 windows and 2 doors, polygons of their own in holes of the walls recessed behind reveals,
/// are found by the network and built; no collision; the GLB validator-clean.
#[test]
fn a_real_lod3_citygml_house_gets_its_windows_and_doors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fzk.glb");
    // The example's recipe, on the fixture wherever it is (the example names it beside the clone).
    let example = std::fs::read_to_string(root().join("examples/fzk_lod3.proxy")).unwrap();
    let style = example.lines().find(|l| l.starts_with("style ")).unwrap();
    let house = shared_data().join("citygml/fzk_haus_lod3_citygml3.gml");
    let r =
        build_json(&[recipe(dir.path(), &house, &format!("{style}\n")).to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let slots = r["slots"].as_array().unwrap();
    let placed = |role: &str| {
        slots.iter().filter(|s| s["role"] == role && s["state"] != "infeasible" && s["asset"].is_string()).count()
    };
    assert!(placed("window") >= 11, "{} windows placed", placed("window"));
    assert!(placed("opening") >= 2, "{} doors placed", placed("opening"));
    assert!(r["ncr"].as_f64().unwrap() >= 0.995, "{}", r["ncr"]);
    for v in validate(&[out.as_path()]) {
        assert_eq!(v["errors"], 0, "{v}");
    }
}

#[test]
fn same_recipe_same_bytes_and_styles_differ() {
    let dir = tempfile::tempdir().unwrap();
    let shell = root().join("examples/timber_house.obj");
    let mut bytes = Vec::new();
    for (i, style) in
        ["a medieval half-timbered house", "a medieval half-timbered house", "a brutalist block in beton brut"]
            .iter()
            .enumerate()
    {
        let out = dir.path().join(format!("{i}.glb"));
        let r = recipe(dir.path(), &shell, &format!("style \"{style}\"\n"));
        let o = run(&["build", r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stdout(&o).contains("NCR"), "{}", stdout(&o));
        bytes.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(bytes[0], bytes[1], "same recipe, same bytes");
    assert_ne!(bytes[0], bytes[2]);
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    assert!(text(&bytes[0]).contains("beam_oak") && !text(&bytes[2]).contains("beam_oak"));
    assert!(text(&bytes[2]).contains("concrete"));
}

#[test]
fn hard_constraints_prevent_collisions() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.glb");
    let (shell, out) = (root().join("examples/timber_house.proxy"), out.to_str().unwrap().to_string());
    let on = build_json(&[shell.to_str().unwrap(), "-o", &out]);
    let off = build_json(&[shell.to_str().unwrap(), "-o", &out, "--no-constraints"]);
    let (a, b) = (on["ncr"].as_f64().unwrap(), off["ncr"].as_f64().unwrap());
    assert_eq!(a, 1.0);
    assert!(b < 0.9, "without the constraints components collide: NCR {b}");
    assert!(off["diagnostics"].as_array().unwrap().iter().any(|d| d["code"] == "collision"));
}

#[test]
fn asset_pins_and_bad_pins() {
    let dir = tempfile::tempdir().unwrap();
    let shell = root().join("examples/timber_house.obj");
    let out = dir.path().join("o.glb");
    let r = recipe(dir.path(), &shell, "style \"a medieval house\"\nfaces where area > 0 asset = \"win_shopfront\"\n");
    let j = build_json(&[r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let windows: Vec<&Value> =
        j["slots"].as_array().unwrap().iter().filter(|s| s["role"] == "window" && s["state"] != "infeasible").collect();
    assert!(!windows.is_empty());
    assert!(windows.iter().all(|s| s["asset"] == "win_shopfront" || s["state"] == "fallback"), "{windows:?}");
    let r = recipe(dir.path(), &shell, "style \"x\"\nface 3 asset = \"win_shopfrnt\"\nedge 3 asset = \"win_plain\"\n");
    let o = run(&["build", r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("r.proxy:3:") && e.contains("unknown-asset") && e.contains("did you mean 'win_shopfront'"),
        "{e}"
    );
    assert!(e.contains("r.proxy:4:") && e.contains("asset-role-mismatch"), "{e}");
}

#[test]
fn a_user_gltf_asset_is_retrieved_and_placed() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib");
    std::fs::create_dir(&lib).unwrap();
    // A box-shaped "window" modelled Y-up, 1 × 1.5 × 0.1.
    let (x, y, z) = (1.0f32, 1.5f32, 0.1f32);
    let tris = vec![
        [[0.0, 0.0, 0.0], [x, 0.0, 0.0], [x, y, 0.0]],
        [[0.0, 0.0, 0.0], [x, y, 0.0], [0.0, y, 0.0]],
        [[0.0, 0.0, z], [x, y, z], [x, 0.0, z]],
    ];
    write_glb(&lib.join("mine.glb"), &[("w", [0.0; 3], tris)]);
    std::fs::write(
        lib.join("mine.toml"),
        "[[asset]]\nid = \"my_window\"\nroles = [\"window\"]\nfamily = \"zorblax window\"\ndescription = \"zorblax\"\nstyle_tags = [\"zorblax\"]\nmaterials = { frame = \"oak\" }\nsize = [1.0, 1.5, 0.1]\ngltf = \"mine.glb\"\n",
    )
    .unwrap();
    let shell = root().join("examples/timber_house.obj");
    let styles = dir.path().join("styles");
    std::fs::create_dir(&styles).unwrap();
    std::fs::write(styles.join("z.toml"), "name = \"zorblax\"\nphrases = [\"zorblax\"]\n[roles.window]\nfamily = \"zorblax window\"\nstyle_tags = [\"zorblax\"]\n").unwrap();
    let out = dir.path().join("o.glb");
    let r = recipe(dir.path(), &shell, "style \"a zorblax house\"\n");
    let j = build_json(&[
        r.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--assets",
        lib.to_str().unwrap(),
        "--styles",
        styles.to_str().unwrap(),
    ]);
    let mine = j["slots"].as_array().unwrap().iter().filter(|s| s["asset"] == "my_window").count();
    assert!(mine > 10, "{mine} windows from the user's asset");
    for v in validate(&[&out]) {
        assert_eq!(v["errors"], 0, "{v}");
    }
    // A broken catalog entry is a clear error naming the file and the asset.
    std::fs::write(
        lib.join("mine.toml"),
        "[[asset]]\nid = \"bad\"\nroles = [\"window\"]\nsize = [1, 1, 1]\ngltf = \"missing.glb\"\n",
    )
    .unwrap();
    let o = run(&["build", r.to_str().unwrap(), "-o", out.to_str().unwrap(), "--assets", lib.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.glb"), "{}", stderr(&o));
}

#[test]
fn render_draws_the_built_building_in_its_materials() {
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("h.glb");
    let o = run(&["build", root().join("examples/timber_house.proxy").to_str().unwrap(), "-o", glb.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = dir.path().join("h.png");
    let o = run(&["render", glb.to_str().unwrap(), "-o", png.to_str().unwrap(), "--size", "200x160"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (600, 160), "three views");
    // Clay-tile roof and dark oak beams show.
    let tile = img.pixels().filter(|p| p.0[0] > 150 && p.0[1] < 130 && p.0[2] < 110).count();
    let oak = img.pixels().filter(|p| p.0[0] < 90 && p.0[1] < 70 && p.0[2] < 60).count();
    assert!(tile > 500 && oak > 100, "tile {tile} oak {oak}");
    // One view, close up: the facade fills it, so little background is left and no roof edge
    // against the sky; a zoom outside 1–16 is refused.
    let close = dir.path().join("c.png");
    let o = run(&[
        "render",
        glb.to_str().unwrap(),
        "-o",
        close.to_str().unwrap(),
        "--size",
        "200x160",
        "--view",
        "1",
        "--zoom",
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(&close).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (200, 160), "one view");
    let background = img.pixels().filter(|p| p.0 == [250, 250, 252]).count();
    assert!(background * 20 < 200 * 160, "{background} background pixels close up");
    let o = run(&["render", glb.to_str().unwrap(), "-o", close.to_str().unwrap(), "--zoom", "0"]);
    assert!(!o.status.success() && stderr(&o).contains("a zoom from 1 to 16"), "{}", stderr(&o));
}

/// A recipe pointing at a raw 3D BAG building (no hand-made OBJ): its coarse walls are cut
/// (`partition auto`), so windows and a door are built; the GLB is validator-clean. `partition off`
/// keeps the shell's own faces (and gets no window); other sizes cut other cells; sizes out of
/// range are an error on their line.
#[test]
fn a_raw_3dbag_building_builds_with_windows_and_partition_controls_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let city = shared_data().join("cityjson/3dbag_b2.city.json");
    let head = "object \"NL.IMBAG.Pand.0503100000028341-0\"\nstyle \"a dutch brick house\"\n";
    let count = |r: &Value, role: &str| r["slots"].as_array().unwrap().iter().filter(|s| s["role"] == role).count();
    let out = dir.path().join("auto.glb");
    let auto = build_json(&[recipe(dir.path(), &city, head).to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(count(&auto, "window") >= 10 && count(&auto, "opening") >= 1, "{}", auto["slots"]);
    assert!(auto["ncr"].as_f64().unwrap() >= 0.995, "{}", auto["colliding"]);
    for v in validate(&[&out]) {
        assert_eq!((v["errors"].as_u64(), v["warnings"].as_u64()), (Some(0), Some(0)), "{v}");
    }
    let off = build_json(&[
        recipe(dir.path(), &city, &format!("{head}partition off\n")).to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let faces = off["slots"].as_array().unwrap().iter().filter(|s| s["kind"] == "face").count();
    assert_eq!((count(&off, "window"), faces), (0, 39), "the shell's own 39 faces");
    let sized = build_json(&[
        recipe(dir.path(), &city, &format!("{head}partition storey 4.5 bay 6\n")).to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        count(&sized, "window") < count(&auto, "window"),
        "fewer, larger cells: {} vs {}",
        count(&sized, "window"),
        count(&auto, "window")
    );
    let bad = recipe(dir.path(), &city, &format!("{head}partition bay 0.5\n"));
    let o = run(&["check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stdout(&o).contains(":4:15: error[param-out-of-range]: partition bay 0.5 m is outside 1..20 m"),
        "{}",
        stdout(&o)
    );
}

/// The GLB's JSON chunk.
fn glb_json(path: &Path) -> Value {
    let b = std::fs::read(path).unwrap();
    let n = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&b[20..20 + n]).unwrap()
}

/// Per role, the base colours (linear RGB) and names of the materials its components are drawn in.
fn role_materials(j: &Value) -> std::collections::BTreeMap<String, Vec<(String, [f64; 3])>> {
    let mut out: std::collections::BTreeMap<String, Vec<(String, [f64; 3])>> = Default::default();
    let nodes = j["nodes"].as_array().unwrap();
    fn walk(j: &Value, nodes: &[Value], n: usize, acc: &mut Vec<(String, [f64; 3])>) {
        let node = &nodes[n];
        if let Some(m) = node["mesh"].as_u64() {
            for p in j["meshes"][m as usize]["primitives"].as_array().unwrap() {
                let mat = &j["materials"][p["material"].as_u64().unwrap() as usize];
                // A textured material's colour is the one its base colour map was baked from.
                let c = match &mat["extras"]["base_color"] {
                    Value::Null => &mat["pbrMetallicRoughness"]["baseColorFactor"],
                    baked => baked,
                };
                let rgb = [0, 1, 2].map(|i| c[i].as_f64().unwrap());
                acc.push((mat["name"].as_str().unwrap().to_string(), rgb));
            }
        }
        for c in node["children"].as_array().into_iter().flatten() {
            walk(j, nodes, c.as_u64().unwrap() as usize, acc);
        }
    }
    for (i, n) in nodes.iter().enumerate() {
        if let Some(role) = n["extras"]["role"].as_str() {
            walk(j, nodes, i, out.entry(role.to_string()).or_default());
        }
    }
    out
}

/// sRGB hex as glTF's linear factors.
fn linear(hex: &str) -> [f64; 3] {
    let c = |i: usize| {
        let s = f64::from(u8::from_str_radix(&hex[1 + 2 * i..3 + 2 * i], 16).unwrap()) / 255.0;
        if s <= 0.04045 { s / 12.92 } else { ((s + 0.055) / 1.055).powf(2.4) }
    };
    [c(0), c(1), c(2)]
}

fn has_colour(mats: &[(String, [f64; 3])], hex: &str) -> bool {
    let want = linear(hex);
    mats.iter().any(|(_, c)| c.iter().zip(want).all(|(a, b)| (a - b).abs() < 2e-3))
}

/// Colours the style text gives parts reach the GLB's materials: blue shutters, a red door,
/// white walls; the glass stays clear, the door's stone surround stone; a thatched roof is drawn in thatch. Recipe pins take
/// names and hex; a value that is no colour is an error on its line.
#[test]
fn colours_in_the_text_and_pins_reach_the_glb_materials() {
    let dir = tempfile::tempdir().unwrap();
    let shell = root().join("examples/house.obj");
    let out = dir.path().join("c.glb");
    let r = recipe(
        dir.path(),
        &shell,
        "style \"a victorian townhouse with blue shutters, a red door, white walls and a thatched roof\"\n",
    );
    let o = run(&["build", r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = role_materials(&glb_json(&out));
    assert!(has_colour(&m["window"], "#2f5d8a"), "blue shutters: {:?}", m["window"]);
    assert!(has_colour(&m["opening"], "#a8322c"), "red door: {:?}", m["opening"]);
    // The door's stone surround and sill keep their stone beside the painted leaf.
    let stone: Vec<_> =
        m["opening"].iter().filter(|(n, _)| n.starts_with("limestone") || n.starts_with("stone")).collect();
    assert!(
        !stone.is_empty() && stone.iter().all(|(n, _)| !n.contains('~')),
        "stone of the red door: {:?}",
        m["opening"]
    );
    assert!(has_colour(&m["empty_wall"], "#f4f3ee"), "white walls: {:?}", m["empty_wall"]);
    assert!(m["window"].iter().any(|(n, _)| n == "glass"), "the glass keeps its own colour: {:?}", m["window"]);
    assert!(m["sloped_roof"].iter().all(|(n, _)| n.starts_with("thatch")), "thatch: {:?}", m["sloped_roof"]);
    let report = &validate(&[&out])[0];
    assert_eq!(report["errors"], 0, "{report}");

    let r = recipe(
        dir.path(),
        &shell,
        "style \"a victorian townhouse with shutters\"\nopening.colour = \"#00FF00\"\nwindow.shutter_colour = navy_blue\n",
    );
    let o = run(&["build", r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = role_materials(&glb_json(&out));
    assert!(has_colour(&m["opening"], "#00ff00"), "{:?}", m["opening"]);
    assert!(has_colour(&m["window"], "#1f2f4f"), "{:?}", m["window"]);

    let r = recipe(dir.path(), &shell, "style \"x\"\nopening.colour = blurple\n");
    let o = run(&["build", r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("r.proxy:3:") && e.contains("bad-value") && e.contains("not a colour"), "{e}");
}

/// The GLB's binary chunk.
fn glb_bin(path: &Path) -> Vec<u8> {
    let b = std::fs::read(path).unwrap();
    let n = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let at = 20 + n;
    let len = u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize;
    b[at + 8..at + 8 + len].to_vec()
}

/// The floats of accessor `a` (tightly packed, as proxybuild writes them), `k` to an element.
fn floats(j: &Value, bin: &[u8], a: u64, k: usize) -> Vec<Vec<f32>> {
    let acc = &j["accessors"][a as usize];
    let view = &j["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let off = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    let count = acc["count"].as_u64().unwrap() as usize;
    (0..count)
        .map(|i| {
            (0..k)
                .map(|c| {
                    let p = off + 4 * (i * k + c);
                    f32::from_le_bytes(bin[p..p + 4].try_into().unwrap())
                })
                .collect()
        })
        .collect()
}

/// The timber house's GLB carries baked textures (base colour, normal, metallic-roughness) for
/// its textured materials, with texture coordinates in metres: every triangle's area in texture
/// space times its tile's size is its area on the building, so a brick or a tile is its real
/// size on every wall and roof plane. `--no-textures` writes flat colours only.
#[test]
fn textures_are_baked_with_texture_coordinates_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = root().join("examples/timber_house.proxy");
    let (out, flat) = (dir.path().join("t.glb"), dir.path().join("flat.glb"));
    build_json(&[recipe.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    build_json(&[recipe.to_str().unwrap(), "-o", flat.to_str().unwrap(), "--no-textures"]);
    let (j, bin) = (glb_json(&out), glb_bin(&out));
    let textured: Vec<usize> = j["materials"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(_, m)| m["extras"]["tile_m"].is_array())
        .map(|(i, _)| i)
        .collect();
    assert!(textured.len() >= 4, "plaster, timber, clay tiles, stone at least: {}", j["materials"]);
    for &i in &textured {
        let m = &j["materials"][i];
        let pbr = &m["pbrMetallicRoughness"];
        for t in [&pbr["baseColorTexture"], &pbr["metallicRoughnessTexture"], &m["normalTexture"]] {
            let tex = &j["textures"][t["index"].as_u64().unwrap() as usize];
            assert_eq!(j["images"][tex["source"].as_u64().unwrap() as usize]["mimeType"], "image/png", "{m}");
        }
    }
    let mut checked = 0;
    for mesh in j["meshes"].as_array().unwrap() {
        for p in mesh["primitives"].as_array().unwrap() {
            let mat = p["material"].as_u64().unwrap() as usize;
            let at = &p["attributes"];
            if !textured.contains(&mat) {
                assert!(at["TEXCOORD_0"].is_null(), "a flat material has no texture coordinates");
                continue;
            }
            let tile: Vec<f64> = j["materials"][mat]["extras"]["tile_m"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let pos = floats(&j, &bin, at["POSITION"].as_u64().unwrap(), 3);
            let uv = floats(&j, &bin, at["TEXCOORD_0"].as_u64().unwrap(), 2);
            let tangents = floats(&j, &bin, at["TANGENT"].as_u64().unwrap(), 4);
            assert_eq!((pos.len(), tangents.len()), (uv.len(), uv.len()));
            for (t, (p, w)) in pos.chunks(3).zip(uv.chunks(3)).enumerate() {
                let v = |a: &[f32]| glam::DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
                let area = (v(&p[1]) - v(&p[0])).cross(v(&p[2]) - v(&p[0])).length() / 2.0;
                let d = |k: usize, c: usize| (w[k][c] - w[0][c]) as f64;
                let uv_area = (d(1, 0) * d(2, 1) - d(1, 1) * d(2, 0)).abs() / 2.0;
                if area > 1e-4 {
                    let metres = uv_area * tile[0] * tile[1];
                    assert!(
                        (metres - area).abs() <= 2e-3 * area + 1e-6,
                        "triangle {t}: {metres} m² in texture, {area} m²"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 1000, "{checked} textured triangles");
    let v = validate(&[&out]);
    assert_eq!((v[0]["errors"].as_u64(), v[0]["warnings"].as_u64()), (Some(0), Some(0)), "{}", v[0]);
    let f = glb_json(&flat);
    assert!(f["images"].is_null() && f["textures"].is_null(), "--no-textures embeds none");
    assert!(std::fs::metadata(&flat).unwrap().len() < std::fs::metadata(&out).unwrap().len());
}

/// `detail low | medium | high`: the same slots placed at every level (details are placed under
/// the same constraints, NCR 100%), more triangles at each level, the budget reported by
/// `build --json` (triangles drawn and stored, textures), a validator-clean GLB at high; the
/// recipe's `detail` statement builds what `--detail` does, and the flag wins over it.
#[test]
fn detail_levels_grow_the_triangles_and_keep_every_slot() {
    let dir = tempfile::tempdir().unwrap();
    let states = |r: &Value| -> Vec<(u64, String, String, String)> {
        r["slots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let t = |k: &str| s[k].as_str().unwrap_or("").to_string();
                (s["id"].as_u64().unwrap(), t("kind"), t("role"), t("state"))
            })
            .collect()
    };
    for name in ["timber_house", "arcade_hall"] {
        let recipe = root().join(format!("examples/{name}.proxy"));
        let mut reports: Vec<(PathBuf, Value)> = Vec::new();
        for d in ["low", "medium", "high"] {
            let out = dir.path().join(format!("{name}_{d}.glb"));
            let r = build_json(&[recipe.to_str().unwrap(), "-o", out.to_str().unwrap(), "--detail", d]);
            assert_eq!(r["detail"], d);
            assert_eq!(r["ncr"].as_f64(), Some(1.0), "{name} at {d}: {}", r["colliding"]);
            let b = &r["budget"];
            assert_eq!(b["triangles_drawn"], r["triangles"], "{b}");
            assert!(b["triangles_stored"].as_u64() < b["triangles_drawn"].as_u64(), "repeated components share: {b}");
            assert!(b["textures"].as_u64() >= Some(4) && b["texture_bytes"].as_u64() > Some(10_000), "{b}");
            assert_eq!(b["bytes"].as_u64(), Some(std::fs::metadata(&out).unwrap().len()));
            if let Some((_, prev)) = reports.last() {
                assert_eq!(states(prev), states(&r), "{name} at {d}: the slots end as at the level below");
                assert!(
                    r["triangles"].as_u64() > prev["triangles"].as_u64(),
                    "{name} at {d}: {} triangles, {} below",
                    r["triangles"],
                    prev["triangles"]
                );
            }
            reports.push((out, r));
        }
        let (high, r) = &reports[2];
        assert!(r["triangles"].as_u64() > reports[1].1["triangles"].as_u64().map(|t| t * 2), "{name}: high is rich");
        // The surfaces' trim at high only: ridge caps and gutters on the roofs, plinths on walls.
        let trims = |glb: &Path, role: &str| {
            let j = glb_json(glb);
            let suffix = format!("_{role}_trim");
            j["nodes"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|n| n["name"].as_str().is_some_and(|s| s.ends_with(&suffix)))
                .count()
        };
        for role in ["sloped_roof", "empty_wall"] {
            assert!(trims(high, role) > 0, "{name}: {role} trim at high");
            assert_eq!(trims(&reports[1].0, role), 0, "{name}: no {role} trim at medium");
        }
        let v = validate(&[high]);
        assert_eq!((v[0]["errors"].as_u64(), v[0]["warnings"].as_u64()), (Some(0), Some(0)), "{}", v[0]);
    }
    // The statement in the recipe (a copy beside the example's shell, same name, same bytes).
    let ws = dir.path().join("ws");
    std::fs::create_dir_all(&ws).unwrap();
    let text = std::fs::read_to_string(root().join("examples/timber_house.proxy")).unwrap().replace(
        "shell \"timber_house.obj\"",
        &format!("shell \"{}\"\ndetail high", root().join("examples/timber_house.obj").display()),
    );
    let copy = ws.join("timber_house.proxy");
    std::fs::write(&copy, text).unwrap();
    let (a, b) = (dir.path().join("a.glb"), dir.path().join("b.glb"));
    assert_eq!(build_json(&[copy.to_str().unwrap(), "-o", a.to_str().unwrap()])["detail"], "high");
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(dir.path().join("timber_house_high.glb")).unwrap());
    build_json(&[copy.to_str().unwrap(), "-o", b.to_str().unwrap(), "--detail", "low"]);
    assert_eq!(std::fs::read(&b).unwrap(), std::fs::read(dir.path().join("timber_house_low.glb")).unwrap());
    let bad = run(&["build", copy.to_str().unwrap(), "--detail", "ultra"]);
    assert!(!bad.status.success() && stderr(&bad).contains("low, medium or high"), "{}", stderr(&bad));
}

/// The highest point (the building's z: meshes are in its Z-up frame, the turn to Y-up is on the
/// root node) of every mesh of the nodes whose name passes `pick`, and the number of such nodes.
fn top_of(j: &Value, pick: impl Fn(&str) -> bool) -> (f64, usize) {
    let mut top = f64::MIN;
    let mut n = 0;
    for node in j["nodes"].as_array().unwrap() {
        let (Some(name), Some(m)) = (node["name"].as_str(), node["mesh"].as_u64()) else { continue };
        if !pick(name) {
            continue;
        }
        n += 1;
        for p in j["meshes"][m as usize]["primitives"].as_array().unwrap() {
            let a = &j["accessors"][p["attributes"]["POSITION"].as_u64().unwrap() as usize];
            top = top.max(a["max"][2].as_f64().unwrap());
        }
    }
    (top, n)
}

/// Chimneys: as many stacks as the style (or the text, or a pin) asks for, on the roof planes,
/// rising above the ridge, under the hard constraints (NCR 100%), validator-clean, a
/// `BuildingInstallation` of their own in CityJSON; none where the style has none or the text
/// says "without chimneys"; and where a roof plane cannot hold one, a `chimney-not-placed`
/// warning on its slot instead of a stack.
#[test]
fn chimneys_stand_where_the_style_asks_and_say_so_where_they_cannot() {
    let dir = tempfile::tempdir().unwrap();
    let shell = root().join("examples/timber_house.obj");
    let build = |name: &str, style: &str, extra: &str| -> (Value, Value, PathBuf) {
        let recipe = dir.path().join(format!("{name}.proxy"));
        std::fs::write(&recipe, format!("shell \"{}\"\nstyle \"{style}\"\n{extra}", shell.display())).unwrap();
        let out = dir.path().join(format!("{name}.glb"));
        let r = build_json(&[recipe.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        (r, glb_json(&out), out)
    };
    let chimney = |s: &str| s.contains("_chimney_");
    let roof = |s: &str| s.ends_with("_sloped_roof");
    for (name, style, extra, want) in [
        ("victorian", "a victorian terrace house in red brick", "", 2),
        ("cottage", "a medieval house with a chimney", "", 1),
        ("counted", "a modern house with three chimneys", "", 3),
        ("pinned", "a victorian terrace house", "sloped_roof.chimneys = 4", 4),
        ("modern", "a modern house", "", 0),
        ("without", "a victorian terrace house without chimneys", "", 0),
    ] {
        let (r, j, out) = build(name, style, extra);
        assert_eq!(r["ncr"].as_f64(), Some(1.0), "{name}: {}", r["colliding"]);
        let (top, n) = top_of(&j, chimney);
        assert_eq!(n, want, "{name}: stacks");
        let not_placed: Vec<&Value> =
            r["diagnostics"].as_array().unwrap().iter().filter(|d| d["code"] == "chimney-not-placed").collect();
        assert!(not_placed.is_empty(), "{name}: {not_placed:?}");
        if want > 0 {
            let (ridge, roofs) = top_of(&j, roof);
            assert!(roofs >= 2, "{name}: the roofs are there");
            assert!(top > ridge + 0.5, "{name}: the stacks rise {:.2} m over the ridge", top - ridge);
            let group = j["nodes"].as_array().unwrap().iter().find(|n| n["name"] == "chimney").unwrap();
            assert_eq!(group["extras"]["count"].as_u64(), Some(want as u64), "{name}: one group of stacks");
            let v = validate(&[&out]);
            assert_eq!((v[0]["errors"].as_u64(), v[0]["warnings"].as_u64()), (Some(0), Some(0)), "{}", v[0]);
        }
    }
    // CityJSON: each stack a BuildingInstallation with its function.
    let recipe = dir.path().join("victorian.proxy");
    let cj = dir.path().join("victorian.city.json");
    let o = run(&["build", recipe.to_str().unwrap(), "-o", cj.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d: Value = serde_json::from_str(&std::fs::read_to_string(&cj).unwrap()).unwrap();
    let stacks = d["CityObjects"]
        .as_object()
        .unwrap()
        .values()
        .filter(|o| o["type"] == "BuildingInstallation" && o["attributes"]["function"] == "chimney")
        .count();
    assert_eq!(stacks, 2);
    // A hut whose roof planes are 0.9 m along the ridge: no stack fits, and the build says so.
    let hut = dir.path().join("hut.obj");
    let (w, dpt) = (0.9, 3.0);
    let v = [
        [0.0, 0.0, 0.0],
        [w, 0.0, 0.0],
        [w, dpt, 0.0],
        [0.0, dpt, 0.0],
        [0.0, 0.0, 2.2],
        [w, 0.0, 2.2],
        [w, dpt, 2.2],
        [0.0, dpt, 2.2],
        [0.0, dpt / 2.0, 3.6],
        [w, dpt / 2.0, 3.6],
    ];
    let faces = ["1 4 3 2", "1 2 6 5", "3 4 8 7", "2 3 7 10 6", "4 1 5 9 8", "5 6 10 9", "7 8 9 10"];
    let mut obj: String = v.iter().map(|p| format!("v {} {} {}\n", p[0], p[1], p[2])).collect();
    obj.extend(faces.iter().map(|f| format!("f {f}\n")));
    std::fs::write(&hut, obj).unwrap();
    let recipe = dir.path().join("hut.proxy");
    std::fs::write(&recipe, "shell \"hut.obj\"\nup z\nstyle \"a victorian hut\"\n").unwrap();
    let r = build_json(&[recipe.to_str().unwrap(), "-o", dir.path().join("hut.glb").to_str().unwrap()]);
    let roofs = r["slots"].as_array().unwrap().iter().filter(|s| s["role"] == "sloped_roof").count();
    assert_eq!(roofs, 2, "{}", r["slots"]);
    let not_placed: Vec<&Value> =
        r["diagnostics"].as_array().unwrap().iter().filter(|d| d["code"] == "chimney-not-placed").collect();
    assert_eq!(not_placed.len(), 2, "{}", r["diagnostics"]);
    for d in not_placed {
        assert_eq!(d["severity"], "warning");
        assert!(d["slot"].as_str().is_some_and(|s| s.starts_with("face ")), "{d}");
        assert!(d["message"].as_str().unwrap().contains("clear of its edges"), "{d}");
    }
    assert_eq!(top_of(&glb_json(&dir.path().join("hut.glb")), chimney).1, 0);
}

/// Quoins and string courses at `detail high`, where the style has them (georgian) or the text
/// asks: each adds stone to the walls' trim, and "without quoins", "without string courses"
/// take it away again, under the hard constraints (NCR 100%). On the raw 3D BAG building, whose
/// cut walls have storey lines free of members and outer corners.
/// The primitives of every trim node whose name ends in `suffix`: a trim node's pieces are its
/// own mesh or its children's.
fn trim_primitives<'a>(j: &'a Value, suffix: &str) -> Vec<&'a Value> {
    let nodes = j["nodes"].as_array().unwrap();
    let mut stack: Vec<&Value> =
        nodes.iter().filter(|n| n["name"].as_str().is_some_and(|s| s.ends_with(suffix))).collect();
    let mut out = Vec::new();
    while let Some(n) = stack.pop() {
        if let Some(m) = n["mesh"].as_u64() {
            out.extend(j["meshes"][m as usize]["primitives"].as_array().unwrap());
        }
        stack.extend(n["children"].as_array().into_iter().flatten().map(|c| &nodes[c.as_u64().unwrap() as usize]));
    }
    out
}

#[test]
fn quoins_and_string_courses_follow_the_style_at_high_detail() {
    let dir = tempfile::tempdir().unwrap();
    let example = std::fs::read_to_string(root().join("examples/bag_raw.proxy")).unwrap();
    let shell = shared_data().join("cityjson/3dbag_b2.city.json");
    let wall_trim = |name: &str, style: &str| -> usize {
        let text = example
            .replace("../../shared/data/cityjson/3dbag_b2.city.json", shell.to_str().unwrap())
            .replace("a dutch brick house, classical, with slate roof", style);
        let recipe = dir.path().join(format!("{name}.proxy"));
        std::fs::write(&recipe, text + "detail high\n").unwrap();
        let out = dir.path().join(format!("{name}.glb"));
        let r = build_json(&[recipe.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_eq!(r["ncr"].as_f64(), Some(1.0), "{name}: {}", r["colliding"]);
        let j = glb_json(&out);
        trim_primitives(&j, "_empty_wall_trim")
            .iter()
            .map(|p| {
                j["accessors"][p["attributes"]["POSITION"].as_u64().unwrap() as usize]["count"].as_u64().unwrap()
                    as usize
            })
            .sum::<usize>()
    };
    let both = wall_trim("both", "a georgian brick house");
    let courses = wall_trim("courses", "a georgian brick house without quoins");
    let quoins = wall_trim("quoins", "a georgian brick house without string courses");
    let neither = wall_trim("neither", "a georgian brick house without quoins, without string courses");
    assert!(neither > 0, "the plinths stay");
    assert!(courses > neither && quoins > neither, "{courses} {quoins} against {neither}");
    assert!(both > courses && both > quoins, "{both}: {courses} {quoins}");
    // A style without them gets them from the text.
    let plain = wall_trim("plain", "a dutch brick house");
    assert!(wall_trim("asked", "a dutch brick house with quoins and string courses") > plain);
}

/// The baked texture maps are kept between runs (`PROXYBUILD_CACHE_DIR`, by default under the
/// user's cache folder): a second `build` reads them instead of baking, and the GLB is the same
/// bytes as one built with the cache off; a kept file that was cut short is baked again and
/// replaced, the GLB still the same.
#[test]
fn baked_maps_are_kept_between_runs_and_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let recipe = root().join("examples/timber_house.proxy");
    let build = |out: &str, cache: &str| -> Vec<u8> {
        let out = dir.path().join(out);
        let o = Command::new(env!("CARGO_BIN_EXE_proxybuild"))
            .args(["build", recipe.to_str().unwrap(), "-o", out.to_str().unwrap()])
            .env("PROXYBUILD_CACHE_DIR", cache)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(out).unwrap()
    };
    let off = build("off.glb", "off");
    let first = build("first.glb", cache.to_str().unwrap());
    let kept: Vec<PathBuf> = std::fs::read_dir(cache.join("maps")).unwrap().map(|e| e.unwrap().path()).collect();
    assert!(kept.len() >= 4, "one file per textured material: {kept:?}");
    let second = build("second.glb", cache.to_str().unwrap());
    assert!(off == first && first == second, "the cache changes no byte");
    let len = std::fs::metadata(&kept[0]).unwrap().len();
    std::fs::write(&kept[0], &std::fs::read(&kept[0]).unwrap()[..(len / 2) as usize]).unwrap();
    assert_eq!(build("third.glb", cache.to_str().unwrap()), off);
    assert_eq!(std::fs::metadata(&kept[0]).unwrap().len(), len, "the cut file was baked again");
}

/// Members are made of what their style names, and a member that meets its neighbours at the
/// style's section is tried slimmer in the same asset before another asset is tried: a
/// neoclassical timber-house frame is stone (its long members a stepped entablature), a
/// Japanese one hinoki, not steel; the arcade hall's engaged columns stand as doric columns
/// (slimmer, θ says so) instead of colliding, and an industrial hall's are rolled steel H
/// columns.
#[test]
fn members_are_made_of_what_their_style_names_and_slim_down_before_changing_asset() {
    let dir = tempfile::tempdir().unwrap();
    let build = |name: &str, shell: &str, style: &str| -> (Value, Value) {
        let shell = root().join(format!("examples/{shell}.obj"));
        let r = recipe(dir.path(), &shell, &format!("style \"{style}\"\ndetail medium\n"));
        let out = dir.path().join(format!("{name}.glb"));
        let j = build_json(&[r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_eq!(j["ncr"].as_f64(), Some(1.0), "{name}: {}", j["colliding"]);
        (j, glb_json(&out))
    };
    let assets = |j: &Value, role: &str| -> std::collections::BTreeMap<String, usize> {
        let mut m = std::collections::BTreeMap::new();
        for s in j["slots"].as_array().unwrap().iter().filter(|s| s["role"] == role) {
            *m.entry(s["asset"].as_str().unwrap_or("(not placed)").to_string()).or_default() += 1;
        }
        m
    };
    let (neo, _) = build("neo", "timber_house", "a neoclassical bank in limestone with columns and a pediment");
    let beams = assets(&neo, "beam");
    assert!(beams.keys().all(|a| a == "beam_entablature" || a == "beam_stone_lintel"), "{beams:?}");
    assert!(beams.get("beam_entablature").is_some_and(|&n| n > 20), "{beams:?}");
    let (jp, _) = build("jp", "timber_house", "a japanese machiya with dark timber lattice and sliding doors");
    let beams = assets(&jp, "beam");
    assert_eq!(beams.keys().collect::<Vec<_>>(), ["beam_hinoki"], "{beams:?}");

    let (hall, glb) = build("hall", "arcade_hall", "a neoclassical bank in limestone with columns and a pediment");
    let pillars = assets(&hall, "pillar");
    assert_eq!(pillars.keys().collect::<Vec<_>>(), ["col_doric"], "{pillars:?}");
    // Slimmer than the style's 0.4 m radius, and the node's θ says how slim.
    let radii: Vec<f64> = glb["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|n| n["extras"]["role"] == "pillar" && n["extras"]["theta_i"].is_object())
        .map(|n| n["extras"]["theta_i"]["radius_or_width_m"].as_f64().unwrap())
        .collect();
    assert!(!radii.is_empty() && radii.iter().all(|&r| (0.15..0.4).contains(&r)), "{radii:?}");
    let (steel, _) = build("steel", "arcade_hall", "an industrial warehouse in brick with steel windows");
    let pillars = assets(&steel, "pillar");
    assert_eq!(pillars.keys().collect::<Vec<_>>(), ["col_steel_h"], "{pillars:?}");
}

/// Steps rise to a door whose sill is above the ground, at medium and high and not at low, in
/// front of the wall, from the ground to the sill; the house still has no collision.
#[test]
fn a_raised_door_gets_steps_from_the_ground() {
    let dir = tempfile::tempdir().unwrap();
    let shell = dir.path().join("raised.obj");
    std::fs::write(&shell, RAISED_DOOR_HOUSE).unwrap();
    // The door is the fifth face; pinned, whatever the model would say of a bare box.
    let steps = |detail: &str| -> Option<(f64, f64, usize)> {
        let r = recipe(
            dir.path(),
            &shell,
            &format!("style \"a georgian brick house\"\nface 4 = opening\ndetail {detail}\n"),
        );
        let out = dir.path().join(format!("{detail}.glb"));
        let j = build_json(&[r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_eq!(j["ncr"].as_f64(), Some(1.0), "{detail}: {}", j["colliding"]);
        let door = j["slots"].as_array().unwrap().iter().find(|s| s["kind"] == "face" && s["id"] == 4).cloned();
        assert_eq!(door.as_ref().map(|d| d["state"].clone()), Some(Value::from("placed")), "{door:?}");
        let g = glb_json(&out);
        let bin = glb_bin(&out);
        let node = g["nodes"].as_array().unwrap().iter().find(|n| n["name"] == "face_004_steps")?.clone();
        // Its triangles in the building's frame (the root node turns it Y-up): z is height.
        let mesh = &g["meshes"][node["mesh"].as_u64().unwrap() as usize];
        let mut pts = Vec::new();
        for p in mesh["primitives"].as_array().unwrap() {
            pts.extend(floats(&g, &bin, p["attributes"]["POSITION"].as_u64().unwrap(), 3));
        }
        let top = pts.iter().map(|p| f64::from(p[2])).fold(f64::MIN, f64::max);
        let foot = pts.iter().map(|p| f64::from(p[2])).fold(f64::MAX, f64::min);
        Some((foot, top, pts.len()))
    };
    assert_eq!(steps("low"), None, "no steps at low");
    // On a site falling 1 m to the back, the flight still starts at the foot of the front wall.
    std::fs::write(&shell, RAISED_DOOR_HOUSE.replace("v 0 6 0\nv 8 6 0", "v 0 6 -1\nv 8 6 -1")).unwrap();
    let (foot, top, _) = steps("medium").expect("steps on the sloping site");
    // The building's frame stands on its lowest point, the back's foot: the front's is 1 m up.
    assert!((foot - 1.0).abs() < 1e-3 && (top - 1.5).abs() < 1e-3, "from the front wall's foot: {foot}..{top}");
    std::fs::write(&shell, RAISED_DOOR_HOUSE).unwrap();
    for d in ["medium", "high"] {
        let (foot, top, n) = steps(d).unwrap_or_else(|| panic!("steps at {d}"));
        assert!(foot.abs() < 1e-3 && (top - 0.5).abs() < 1e-3, "{d}: from the ground to the sill, {foot}..{top}");
        assert_eq!(n, 3 * 36, "{d}: three steps of 0.5/3 m");
    }
}

/// Verge boards run under the roof's sloping edges where the style has them (a victorian
/// house's are painted white), and the text can take them away.
#[test]
fn verge_boards_follow_the_style_at_high_detail() {
    let dir = tempfile::tempdir().unwrap();
    let shell = root().join("examples/timber_house.obj");
    let painted = |name: &str, style: &str| -> usize {
        let r = recipe(dir.path(), &shell, &format!("style \"{style}\"\ndetail high\n"));
        let out = dir.path().join(format!("{name}.glb"));
        let j = build_json(&[r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_eq!(j["ncr"].as_f64(), Some(1.0), "{name}: {}", j["colliding"]);
        let g = glb_json(&out);
        let white = g["materials"].as_array().unwrap().iter().position(|m| m["name"] == "timber_painted_white");
        let white = white.map(|w| w as u64);
        trim_primitives(&g, "_sloped_roof_trim")
            .iter()
            .filter(|p| white.is_some() && p["material"].as_u64() == white)
            .count()
    };
    assert!(painted("victorian", "a victorian house in red brick") > 0);
    assert_eq!(painted("without", "a victorian house in red brick without bargeboards"), 0);
    assert_eq!(painted("bauhaus", "a bauhaus block in white render"), 0);
}

/// A box under a gable roof that oversails its walls by 0.6 m (as real LoD2 roofs do): the wall
/// tops lie in the roof planes, not on their edges.
const OVERSAILING_ROOF_HOUSE: &str = "\
v 0 0 0\nv 8 0 0\nv 8 6 0\nv 0 6 0\nv 0 0 5\nv 8 0 5\nv 8 6 5\nv 0 6 5\nv 0 3 8\nv 8 3 8
v -0.5 -0.6 4.4\nv 8.5 -0.6 4.4\nv 8.5 3 8\nv -0.5 3 8\nv -0.5 6.6 4.4\nv 8.5 6.6 4.4
f 1 4 3 2\nf 1 2 6 5\nf 3 4 8 7\nf 4 1 5 9 8\nf 2 3 7 10 6\nf 11 12 13 14\nf 16 15 14 13
";

/// A downpipe up a wall's corner meets the roof that oversails it: it is built stopping short
/// under the eave, from the ground, its θ saying the length built, rather than left out.
#[test]
fn a_downpipe_stops_under_an_oversailing_roof() {
    let dir = tempfile::tempdir().unwrap();
    let shell = dir.path().join("eaves.obj");
    std::fs::write(&shell, OVERSAILING_ROOF_HOUSE).unwrap();
    let body = "style \"a victorian brick house\"\npartition off\n\
                edges where slope > 80 and z_min < 0.1 = pipe\nfaces where slope > 30 and slope < 80 = sloped_roof\n";
    let r = recipe(dir.path(), &shell, body);
    let out = dir.path().join("eaves.glb");
    let j = build_json(&[r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(j["ncr"].as_f64(), Some(1.0), "{}", j["colliding"]);
    let pipes: Vec<&Value> = j["slots"].as_array().unwrap().iter().filter(|s| s["role"] == "pipe").collect();
    assert_eq!(pipes.len(), 4, "the four corners are pinned: {pipes:?}");
    assert!(pipes.iter().all(|s| s["state"] == "placed"), "{pipes:?}");
    let g = glb_json(&out);
    let nodes: Vec<&Value> = g["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|n| n["name"].as_str().is_some_and(|x| x.ends_with("_pipe")))
        .collect();
    assert_eq!(nodes.len(), 4);
    for n in nodes {
        let length = n["extras"]["theta_i"]["length_m"].as_f64().unwrap();
        assert!((2.5..4.8).contains(&length), "{}: stopped short of the 5 m corner: {length}", n["name"]);
        // Drawn along its local x from its foot, which stands on the ground.
        let mesh = &g["meshes"][n["mesh"].as_u64().unwrap() as usize];
        let top = mesh["primitives"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| g["accessors"][p["attributes"]["POSITION"].as_u64().unwrap() as usize]["max"][0].as_f64().unwrap())
            .fold(f64::MIN, f64::max);
        assert!((top - length).abs() < 1e-3, "{}: drawn {top} m long, θ says {length}", n["name"]);
        assert!(n["translation"][2].as_f64().unwrap().abs() < 1e-3, "{}: from the ground", n["name"]);
    }

    // A corner split at 2.5 m (as a cut shell's storey line splits it) is one downpipe in two
    // edges: the lower goes on into the upper, so only the upper has a hopper at its head.
    let split = OVERSAILING_ROOF_HOUSE
        .replace("v 8.5 6.6 4.4\n", "v 8.5 6.6 4.4\nv 0 0 2.5\n")
        .replace("f 1 2 6 5\n", "f 1 2 6 5 17\n")
        .replace("f 4 1 5 9 8\n", "f 4 1 17 5 9 8\n");
    std::fs::write(&shell, split).unwrap();
    let r = recipe(dir.path(), &shell, &body.replace("slope > 80 and z_min < 0.1", "slope > 80"));
    let j = build_json(&[r.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(j["ncr"].as_f64(), Some(1.0), "{}", j["colliding"]);
    let placed = j["slots"].as_array().unwrap().iter().filter(|s| s["role"] == "pipe" && s["state"] == "placed");
    assert_eq!(placed.count(), 5, "{}", j["slots"]);
    let g = glb_json(&out);
    // (foot, length, has a hopper: the head's box is wider than the pipe and its brackets)
    let mut runs: Vec<(f64, f64, bool)> = g["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|n| n["name"].as_str().is_some_and(|x| x.ends_with("_pipe")))
        .map(|n| {
            let mesh = &g["meshes"][n["mesh"].as_u64().unwrap() as usize];
            let max = |i: usize| {
                mesh["primitives"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| {
                        g["accessors"][p["attributes"]["POSITION"].as_u64().unwrap() as usize]["max"][i]
                            .as_f64()
                            .unwrap()
                    })
                    .fold(f64::MIN, f64::max)
            };
            (n["translation"][2].as_f64().unwrap(), max(0), max(1) > 0.1)
        })
        .collect();
    runs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let lower: Vec<_> = runs.iter().filter(|r| (r.1 - 2.5).abs() < 1e-3 && r.0.abs() < 1e-3).collect();
    assert_eq!(lower.len(), 1, "the split corner's lower edge, whole: {runs:?}");
    assert!(!lower[0].2, "no hopper where the pipe goes on up: {runs:?}");
    // Drawn from the edge's first vertex, which may be its head: it spans 2.5 m up to under the eave.
    let upper: Vec<_> = runs.iter().filter(|r| (r.0 - 2.5).abs() < 1e-3 || (r.0 - r.1 - 2.5).abs() < 1e-3).collect();
    assert!(
        upper.len() == 1 && upper[0].2 && upper[0].1 < 2.5,
        "the upper edge stops short, with the hopper: {runs:?}"
    );
    assert_eq!(runs.iter().filter(|r| r.2).count(), 4, "one hopper a downpipe: {runs:?}");
}

//! Helpers shared by the end-to-end tests: the shared fixtures, running the binary, and a tiny
//! GLB writer for loader tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The real fixtures (`cityjson/`, `citygml/`, `obj/`): `PROXYBUILD_SHARED_DATA`, else
/// `../shared/data` beside the project, else the cache `tools/fetch-fixtures` fills. They are
/// required: when none has them the test fails, naming the fetch command, rather than skipping.
pub fn shared_data() -> PathBuf {
    let env = std::env::var_os("PROXYBUILD_SHARED_DATA").map(PathBuf::from);
    let beside = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    let places = fixture_places(env, beside, fixture_cache());
    match find_fixtures(&places) {
        Some(dir) => dir,
        None => panic!(
            "shared fixtures not found in {}: run `python3 tools/fetch-fixtures` (it downloads them into the cache), \
             or set PROXYBUILD_SHARED_DATA to a folder that has them",
            places.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// Where `tools/fetch-fixtures` puts the fixtures: `PROXYBUILD_FIXTURE_CACHE`, else
/// `$XDG_CACHE_HOME/proxybuild/fixtures`, else `~/.cache/proxybuild/fixtures`.
pub fn fixture_cache() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("PROXYBUILD_FIXTURE_CACHE") {
        return Some(PathBuf::from(dir));
    }
    let cache = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(cache.join("proxybuild/fixtures"))
}

/// The places to look, in order: the variable, beside the project, the cache.
pub fn fixture_places(env: Option<PathBuf>, beside: PathBuf, cache: Option<PathBuf>) -> Vec<PathBuf> {
    env.into_iter().chain([beside]).chain(cache).collect()
}

/// The first place that holds the fixtures.
pub fn find_fixtures(places: &[PathBuf]) -> Option<PathBuf> {
    places.iter().find(|p| p.join("cityjson").is_dir()).cloned()
}

pub fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_proxybuild")).args(args).output().expect("run proxybuild")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Run `inspect --json` and parse the report; panics with stderr if it failed.
pub fn inspect_json(path: &Path, extra: &[&str]) -> serde_json::Value {
    let p = path.to_string_lossy();
    let mut args = vec!["inspect", p.as_ref(), "--json"];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "inspect {} failed: {}", path.display(), stderr(&o));
    serde_json::from_slice(&o.stdout).expect("inspect --json prints JSON")
}

/// One node of a test GLB: its name, translation and triangles (position triples, Y-up).
pub type GlbNode<'a> = (&'a str, [f32; 3], Vec<[[f32; 3]; 3]>);

/// A GLB with one mesh per node.
pub fn write_glb(path: &Path, nodes: &[GlbNode]) {
    use gltf::json;
    use json::validation::Checked::Valid;
    use json::validation::USize64;
    let mut root = json::Root::default();
    let mut bin: Vec<u8> = Vec::new();
    let buffer = json::Index::new(0);
    let mut scene_nodes = Vec::new();
    for (name, t, tris) in nodes {
        let pts: Vec<[f32; 3]> = tris.iter().flatten().copied().collect();
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for p in &pts {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        let offset = bin.len();
        for p in &pts {
            for c in p {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        let view = root.push(json::buffer::View {
            buffer,
            byte_length: USize64::from(pts.len() * 12),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: Some(Valid(json::buffer::Target::ArrayBuffer)),
            extensions: None,
            extras: Default::default(),
        });
        let acc = root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(pts.len()),
            component_type: Valid(json::accessor::GenericComponentType(json::accessor::ComponentType::F32)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(json::accessor::Type::Vec3),
            min: Some(json::Value::from(min.to_vec())),
            max: Some(json::Value::from(max.to_vec())),
            name: None,
            normalized: false,
            sparse: None,
        });
        let mut attributes = std::collections::BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), acc);
        let mesh = root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: None,
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: None,
                material: None,
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
        });
        scene_nodes.push(root.push(json::Node {
            mesh: Some(mesh),
            name: Some(name.to_string()),
            translation: Some(*t),
            ..Default::default()
        }));
    }
    root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let scene = root.push(json::Scene { extensions: None, extras: Default::default(), name: None, nodes: scene_nodes });
    root.scene = Some(scene);
    let mut js = json::serialize::to_vec(&root).unwrap();
    while js.len() % 4 != 0 {
        js.push(b' ');
    }
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: js.into(),
        bin: Some(bin.into()),
    };
    std::fs::write(path, glb.to_vec().unwrap()).unwrap();
}

/// Triangles of an axis-aligned box in glTF's Y-up frame, two per side, outward winding.
pub fn box_triangles(size: [f32; 3]) -> Vec<[[f32; 3]; 3]> {
    let [x, y, z] = size;
    let c = |i: usize| {
        [if i & 1 != 0 { x } else { 0.0 }, if i & 2 != 0 { y } else { 0.0 }, if i & 4 != 0 { z } else { 0.0 }]
    };
    // Quads (outward, counter-clockwise seen from outside) on corner ids (bit0 x, bit1 y, bit2 z).
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    let mut t = Vec::new();
    for q in quads {
        t.push([c(q[0]), c(q[1]), c(q[2])]);
        t.push([c(q[0]), c(q[2]), c(q[3])]);
    }
    t
}

/// How [`triangulate_cityjson`] writes each surface.
#[derive(Clone, Copy, Default)]
pub struct Triangulation {
    /// Put a vertex on the middle of every third ring edge first, in this surface only (its
    /// neighbour keeps the long edge: a T-junction).
    pub tjunctions: bool,
    /// Write every triangle twice, back to back.
    pub double_sided: bool,
    /// A convex surface without holes as a fan from its first corner, as glTF exporters and
    /// game engines write polygons (long slivers from one corner); the others earcut.
    pub fan: bool,
}

/// Copy a CityJSON file with every surface of every MultiSurface / CompositeSurface / Solid
/// earcut into triangles, each keeping its surface's semantic value: triangulated real data, as
/// modelling tools and game engines write it, scored on the same semantics.
pub fn triangulate_cityjson(src: &Path, dst: &Path, how: Triangulation) {
    use glam::DVec3;
    use serde_json::{Value, json};
    let mut cj: Value = serde_json::from_slice(&std::fs::read(src).unwrap()).unwrap();
    let (scale, translate) = match cj.get("transform") {
        Some(t) => {
            ([0, 1, 2].map(|k| t["scale"][k].as_f64().unwrap()), [0, 1, 2].map(|k| t["translate"][k].as_f64().unwrap()))
        }
        None => ([1.0; 3], [0.0; 3]),
    };
    let mut verts: Vec<DVec3> = cj["vertices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| DVec3::from([0, 1, 2].map(|k| v[k].as_f64().unwrap() * scale[k] + translate[k])))
        .collect();
    let surface = |rings: &Value, verts: &mut Vec<DVec3>| -> Vec<[u32; 3]> {
        let mut rings: Vec<Vec<u32>> = rings
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_array().unwrap().iter().map(|i| i.as_u64().unwrap() as u32).collect())
            .collect();
        if how.tjunctions {
            for r in rings.iter_mut() {
                let mut out = Vec::new();
                for k in 0..r.len() {
                    out.push(r[k]);
                    if k % 3 == 1 {
                        let (a, b) = (verts[r[k] as usize], verts[r[(k + 1) % r.len()] as usize]);
                        verts.push((a + b) * 0.5);
                        out.push(verts.len() as u32 - 1);
                    }
                }
                *r = out;
            }
        }
        let pts: Vec<Vec<DVec3>> = rings.iter().map(|r| r.iter().map(|&i| verts[i as usize]).collect()).collect();
        let n = proxybuild::geom::ring_area_vector2(&pts[0]).normalize_or_zero();
        let convex = |p: &[DVec3]| {
            (0..p.len()).all(|k| {
                let (a, b, c) = (p[k], p[(k + 1) % p.len()], p[(k + 2) % p.len()]);
                (b - a).cross(c - b).dot(n) >= -1e-12
            })
        };
        if how.fan && rings.len() == 1 && convex(&pts[0]) {
            let r = &rings[0];
            return (1..r.len().saturating_sub(1))
                .filter(|&k| (pts[0][k] - pts[0][0]).cross(pts[0][k + 1] - pts[0][0]).length() > 0.0)
                .map(|k| [r[0], r[k], r[k + 1]])
                .collect();
        }
        let flat: Vec<u32> = rings.iter().flatten().copied().collect();
        let all: Vec<DVec3> = pts.iter().flatten().copied().collect();
        proxybuild::geom::triangulate(&pts, n)
            .into_iter()
            .filter_map(|t| {
                let tn = (all[t[1]] - all[t[0]]).cross(all[t[2]] - all[t[0]]);
                let t = if tn.dot(n) < 0.0 { [t[0], t[2], t[1]] } else { t };
                (tn.length() > 0.0).then(|| t.map(|i| flat[i]))
            })
            .collect()
    };
    let objects: Vec<String> = cj["CityObjects"].as_object().unwrap().keys().cloned().collect();
    for id in objects {
        let Some(geoms) = cj["CityObjects"][&id].get("geometry").and_then(Value::as_array).cloned() else { continue };
        let mut new_geoms = Vec::new();
        for mut g in geoms {
            let kind = g["type"].as_str().unwrap_or("").to_string();
            let solid = kind == "Solid";
            if !(solid || kind == "MultiSurface" || kind == "CompositeSurface") {
                new_geoms.push(g);
                continue;
            }
            let shells: Vec<Value> =
                if solid { g["boundaries"].as_array().unwrap().clone() } else { vec![g["boundaries"].clone()] };
            let values: Option<Vec<Value>> = g
                .get("semantics")
                .map(|s| if solid { s["values"].as_array().unwrap().clone() } else { vec![s["values"].clone()] });
            let (mut nb, mut nv) = (Vec::new(), Vec::new());
            for (si, sh) in shells.iter().enumerate() {
                let (mut b, mut v) = (Vec::new(), Vec::new());
                for (fi, rings) in sh.as_array().unwrap().iter().enumerate() {
                    let val =
                        values.as_ref().map(|vs| vs[si].get(fi).cloned().unwrap_or(Value::Null)).unwrap_or(Value::Null);
                    for t in surface(rings, &mut verts) {
                        b.push(json!([t]));
                        v.push(val.clone());
                        if how.double_sided {
                            b.push(json!([[t[0], t[2], t[1]]]));
                            v.push(val.clone());
                        }
                    }
                }
                nb.push(Value::Array(b));
                nv.push(Value::Array(v));
            }
            g["boundaries"] = if solid { Value::Array(nb) } else { nb.remove(0) };
            if kind == "CompositeSurface" || (how.double_sided && solid) {
                // A double-sided mesh is no solid: write its shells' surfaces as one MultiSurface.
                if solid {
                    let all: Vec<Value> = g["boundaries"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .flat_map(|s| s.as_array().unwrap().clone())
                        .collect();
                    g["boundaries"] = Value::Array(all);
                    nv = vec![Value::Array(nv.iter().flat_map(|v| v.as_array().unwrap().clone()).collect())];
                }
                g["type"] = json!("MultiSurface");
            }
            if let Some(s) = g.get_mut("semantics") {
                s["values"] = if g_is_solid(&kind, how) { Value::Array(nv) } else { nv.remove(0) };
            }
            new_geoms.push(g);
        }
        cj["CityObjects"][&id]["geometry"] = Value::Array(new_geoms);
    }
    let lo = verts.iter().fold(DVec3::splat(f64::INFINITY), |a, b| a.min(*b));
    cj["transform"] = json!({"scale": [0.001, 0.001, 0.001], "translate": [lo.x, lo.y, lo.z]});
    cj["vertices"] = Value::Array(
        verts
            .iter()
            .map(|v| {
                json!([
                    ((v.x - lo.x) / 0.001).round() as i64,
                    ((v.y - lo.y) / 0.001).round() as i64,
                    ((v.z - lo.z) / 0.001).round() as i64
                ])
            })
            .collect(),
    );
    std::fs::write(dst, serde_json::to_vec(&cj).unwrap()).unwrap();
}

fn g_is_solid(kind: &str, how: Triangulation) -> bool {
    kind == "Solid" && !how.double_sided
}

/// Copy a CityJSON file with the surfaces of every object's `lod` geometry in one MultiSurface
/// object `all`, semantics kept: a block or a tile as one shell, hundreds of metres wide.
pub fn combine_cityjson(src: &Path, dst: &Path, lod: &str) {
    use serde_json::{Value, json};
    let mut cj: Value = serde_json::from_slice(&std::fs::read(src).unwrap()).unwrap();
    let (mut surfaces, mut values, mut types): (Vec<Value>, Vec<Value>, Vec<String>) = (vec![], vec![], vec![]);
    for o in cj["CityObjects"].as_object().unwrap().values() {
        for g in o.get("geometry").and_then(Value::as_array).into_iter().flatten() {
            if g["lod"].as_str() != Some(lod) {
                continue;
            }
            let solid = g["type"] == "Solid";
            let shells: Vec<Value> =
                if solid { g["boundaries"].as_array().unwrap().clone() } else { vec![g["boundaries"].clone()] };
            let vals: Vec<Value> = if solid {
                g["semantics"]["values"].as_array().unwrap().clone()
            } else {
                vec![g["semantics"]["values"].clone()]
            };
            for (sh, vs) in shells.iter().zip(&vals) {
                for (rings, v) in sh.as_array().unwrap().iter().zip(vs.as_array().unwrap()) {
                    let t =
                        g["semantics"]["surfaces"][v.as_u64().unwrap() as usize]["type"].as_str().unwrap().to_string();
                    if !types.contains(&t) {
                        types.push(t.clone());
                    }
                    surfaces.push(rings.clone());
                    values.push(json!(types.iter().position(|x| *x == t).unwrap()));
                }
            }
        }
    }
    let sem: Vec<Value> = types.iter().map(|t| json!({"type": t})).collect();
    cj["CityObjects"] = json!({"all": {"type": "Building", "geometry": [{"type": "MultiSurface", "lod": lod,
        "boundaries": surfaces, "semantics": {"surfaces": sem, "values": values}}]}});
    std::fs::write(dst, serde_json::to_vec(&cj).unwrap()).unwrap();
}

/// A house whose ground floor is raised half a metre: a box 8 × 6 × 6 m, its front wall cut
/// round a door whose sill is 0.5 m up (OBJ, Z up).
pub const RAISED_DOOR_HOUSE: &str = "\
v 0 0 0\nv 8 0 0\nv 8 0 0.5\nv 4 0 0.5\nv 3 0 0.5\nv 0 0 0.5\nv 0 0 6\nv 3 0 6\nv 4 0 6\nv 8 0 6\nv 3 0 2.7\nv 4 0 2.7
v 0 6 0\nv 8 6 0\nv 8 6 6\nv 0 6 6
f 1 2 3 4 5 6\nf 6 5 11 8 7\nf 4 3 10 9 12\nf 11 12 9 8\nf 5 4 12 11
f 14 13 16 15\nf 1 6 7 16 13\nf 2 14 15 10 3\nf 1 13 14 2\nf 7 8 9 10 15 16
";

/// How [`cityjson_glb_nodes`] cuts a city into glTF nodes.
#[derive(Clone, Copy, PartialEq)]
pub enum GlbSplit {
    /// One node a building (its parts' surfaces together), as city exporters write a city.
    Buildings,
    /// Two nodes a building, its roofs alone and the rest: a building exported in parts.
    RoofsApart,
}

/// The buildings of a CityJSON file's `lod` geometry as glTF nodes (earcut triangles, in metres
/// about the file's lowest corner): named by building id (`ID roof` for a roof node), Y up as
/// glTF says, or left Z up (`z_up`) as many GIS exports wrongly write them.
pub fn cityjson_glb_nodes(src: &Path, lod: &str, split: GlbSplit, z_up: bool) -> Vec<(String, Vec<[[f32; 3]; 3]>)> {
    use glam::DVec3;
    use serde_json::Value;
    let cj: Value = serde_json::from_slice(&std::fs::read(src).unwrap()).unwrap();
    let t = &cj["transform"];
    let verts: Vec<DVec3> = cj["vertices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            DVec3::from([0, 1, 2].map(|k| {
                v[k].as_f64().unwrap() * t["scale"][k].as_f64().unwrap_or(1.0)
                    + t["translate"][k].as_f64().unwrap_or(0.0)
            }))
        })
        .collect();
    let lo = verts.iter().fold(DVec3::splat(f64::INFINITY), |a, b| a.min(*b));
    let to_file = |p: DVec3| {
        let q = p - lo;
        if z_up { [q.x as f32, q.y as f32, q.z as f32] } else { [q.x as f32, q.z as f32, -q.y as f32] }
    };
    let objects = cj["CityObjects"].as_object().unwrap();
    let mut nodes = Vec::new();
    for (id, o) in objects {
        if o.get("parents").is_some_and(|p| p.as_array().is_some_and(|a| !a.is_empty())) {
            continue;
        }
        let mut members = vec![o];
        for c in o.get("children").and_then(Value::as_array).into_iter().flatten() {
            members.extend(c.as_str().and_then(|c| objects.get(c)));
        }
        let (mut rest, mut roofs) = (Vec::new(), Vec::new());
        for m in members {
            for g in m.get("geometry").and_then(Value::as_array).into_iter().flatten() {
                let glod = match &g["lod"] {
                    Value::String(s) => s.clone(),
                    v => v.to_string(),
                };
                if glod != lod {
                    continue;
                }
                let solid = g["type"] == "Solid";
                let shells: Vec<Value> =
                    if solid { g["boundaries"].as_array().unwrap().clone() } else { vec![g["boundaries"].clone()] };
                let vals: Vec<Value> = match g.get("semantics") {
                    Some(s) if solid => s["values"].as_array().unwrap().clone(),
                    Some(s) => vec![s["values"].clone()],
                    None => vec![Value::Null; shells.len()],
                };
                for (sh, vs) in shells.iter().zip(&vals) {
                    for (fi, rings) in sh.as_array().unwrap().iter().enumerate() {
                        let kind = vs
                            .get(fi)
                            .and_then(Value::as_u64)
                            .and_then(|v| g["semantics"]["surfaces"][v as usize]["type"].as_str())
                            .unwrap_or("");
                        let pts: Vec<Vec<DVec3>> = rings
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|r| {
                                r.as_array().unwrap().iter().map(|i| verts[i.as_u64().unwrap() as usize]).collect()
                            })
                            .collect();
                        let n = proxybuild::geom::ring_area_vector2(&pts[0]).normalize_or_zero();
                        let all: Vec<DVec3> = pts.iter().flatten().copied().collect();
                        let into =
                            if split == GlbSplit::RoofsApart && kind == "RoofSurface" { &mut roofs } else { &mut rest };
                        for tri in proxybuild::geom::triangulate(&pts, n) {
                            let tn = (all[tri[1]] - all[tri[0]]).cross(all[tri[2]] - all[tri[0]]);
                            let tri = if tn.dot(n) < 0.0 { [tri[0], tri[2], tri[1]] } else { tri };
                            // Mirroring Z up into Y up keeps the winding (a rotation).
                            into.push(tri.map(|i| to_file(all[i])));
                        }
                    }
                }
            }
        }
        if !rest.is_empty() {
            nodes.push((id.clone(), rest));
        }
        if !roofs.is_empty() {
            nodes.push((format!("{id} roof"), roofs));
        }
    }
    nodes
}

//! End-to-end: `proxybuild dataset` writes shells the loader reads back face for face and edge
//! for edge, deterministically, with every role present.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use common::*;
use proxybuild::shell::{self, LoadOptions};
use serde_json::Value;

fn generate(dir: &Path, count: usize, seed: u64) -> Value {
    let o =
        run(&["dataset", "--count", &count.to_string(), "--seed", &seed.to_string(), "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&std::fs::read(dir.join("card.json")).unwrap()).unwrap()
}

#[test]
fn generated_shells_load_back_with_their_labels() {
    let dir = tempfile::tempdir().unwrap();
    let card = generate(dir.path(), 120, 11);
    let mut checked = 0;
    for split in ["train", "val", "test"] {
        for entry in std::fs::read_dir(dir.path().join(split)).unwrap() {
            let path = entry.unwrap().path();
            // Shells are OBJ, or CityJSON where a face has holes (LoD3 openings).
            let Some(name) = proxybuild::proxy::data::shell_name(&path) else { continue };
            let labels: Value =
                serde_json::from_slice(&std::fs::read(path.with_file_name(format!("{name}.labels.json"))).unwrap())
                    .unwrap();
            let shells = shell::load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(shells.len(), 1);
            let s = &shells[0];
            assert!(s.dropped.is_empty(), "{}: dropped {:?}", path.display(), s.dropped);
            // A triangulated shell's triangles are merged back into its polygons (`shell::merge`):
            // every merged triangle carries its polygon's role.
            let face_labels = labels["faces"].as_array().unwrap();
            let merged: usize = s.faces.iter().map(|f| f.merged.len()).sum();
            assert_eq!(s.faces.len() + merged, face_labels.len(), "{}", path.display());
            for f in &s.faces {
                assert!(f.merged.iter().all(|&m| face_labels[m] == face_labels[f.input_index]), "{}", path.display());
            }
            assert_eq!(s.tjunction_splits, 0, "{}: the generator leaves no T-junction", path.display());
            // Edge for edge: the loader's edges, as file vertex pairs, are exactly the labelled ones.
            let loaded: BTreeSet<[u32; 2]> = s
                .edges
                .iter()
                .map(|e| {
                    let (a, b) = (s.input_vertex[e.v[0] as usize], s.input_vertex[e.v[1] as usize]);
                    [a.min(b), a.max(b)]
                })
                .collect();
            let labelled: BTreeSet<[u32; 2]> = labels["edges"]
                .as_array()
                .unwrap()
                .iter()
                .map(|e| [e["v"][0].as_u64().unwrap() as u32, e["v"][1].as_u64().unwrap() as u32])
                .collect();
            // Merging leaves out the diagonals inside a polygon, never a labelled edge.
            assert!(loaded.is_subset(&labelled), "{}", path.display());
            if merged == 0 {
                assert_eq!(loaded, labelled, "{}", path.display());
            }
            for e in labels["edges"].as_array().unwrap() {
                let v = [e["v"][0].as_u64().unwrap() as u32, e["v"][1].as_u64().unwrap() as u32];
                assert!(loaded.contains(&v) || e["role"] == "null", "{}: labelled edge {v:?} lost", path.display());
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 120);
    assert_eq!(card["count"], 120);
}

/// LoD3 openings (`Lod3` in the generator): the wall is one polygon with a hole per window, the
/// window its own polygon, in the hole (sharing its ring), recessed behind it with reveals, or
/// floating inside it; written as CityJSON, since OBJ has no holes, and read back with its holes.
/// A window in parts (issue 41) is a frame with a hole per pane, each filled by its pane, all of
/// the window's role.
#[test]
fn lod3_openings_are_polygons_in_holes_of_their_wall() {
    let dir = tempfile::tempdir().unwrap();
    generate(dir.path(), 80, 3);
    let (mut shells, mut holes, mut welded, mut recessed, mut floating) = (0, 0, 0, 0, 0);
    let mut panes = 0;
    for split in ["train", "val", "test"] {
        for entry in std::fs::read_dir(dir.path().join(split)).unwrap() {
            let path = entry.unwrap().path();
            if !path.to_string_lossy().ends_with(".city.json") {
                continue;
            }
            let name = proxybuild::proxy::data::shell_name(&path).unwrap().to_string();
            let labels: Value =
                serde_json::from_slice(&std::fs::read(path.with_file_name(format!("{name}.labels.json"))).unwrap())
                    .unwrap();
            let s = &shell::load(&path, &LoadOptions::default()).unwrap()[0];
            shells += 1;
            let role = |f: &proxybuild::shell::Face| labels["faces"][f.input_index].as_str().unwrap().to_string();
            let pos = |v: u32| s.vertices[v as usize];
            let ring_set = |r: &[u32]| -> BTreeSet<u32> { r.iter().copied().collect() };
            for frame in s.faces.iter().filter(|f| f.rings.len() > 1 && role(f) != "empty_wall") {
                let r = role(frame);
                assert!(matches!(r.as_str(), "window" | "opening"), "{name}: only walls and frames have holes: {r}");
                for hole in &frame.rings[1..] {
                    let pane = s.faces.iter().find(|f| f.rings.len() == 1 && ring_set(&f.rings[0]) == ring_set(hole));
                    let pane = pane.unwrap_or_else(|| panic!("{name}: a frame's hole with no pane in it"));
                    assert_eq!(role(pane), r, "{name}: a pane takes its frame's role");
                    panes += 1;
                }
            }
            for wall in s.faces.iter().filter(|f| f.rings.len() > 1 && role(f) == "empty_wall") {
                for hole in &wall.rings[1..] {
                    holes += 1;
                    let hv: BTreeSet<u32> = hole.iter().copied().collect();
                    let centre = hole.iter().map(|&v| pos(v)).sum::<glam::DVec3>() / hole.len() as f64;
                    // The opening in this hole: the window or door face on its ring (a frame or a
                    // window of one polygon, welded), else the one nearest its centre.
                    let is_opening = |f: &&proxybuild::shell::Face| matches!(role(f).as_str(), "window" | "opening");
                    let on_ring = s.faces.iter().filter(is_opening).find(|f| ring_set(&f.rings[0]) == hv);
                    let opening = on_ring
                        .or_else(|| {
                            s.faces.iter().filter(is_opening).min_by(|a, b| {
                                let c = |f: &proxybuild::shell::Face| {
                                    f.rings[0].iter().map(|&v| pos(v)).sum::<glam::DVec3>() / f.rings[0].len() as f64
                                };
                                c(a).distance(centre).total_cmp(&c(b).distance(centre))
                            })
                        })
                        .unwrap_or_else(|| panic!("{name}: a hole with no opening"));
                    let ov: BTreeSet<u32> = opening.rings[0].iter().copied().collect();
                    if ov == hv {
                        welded += 1;
                    } else if s.faces.iter().any(|f| {
                        // A reveal joins the hole's ring to the recessed opening's.
                        f.rings[0].iter().any(|v| hv.contains(v)) && f.rings[0].iter().any(|v| ov.contains(v))
                    }) {
                        recessed += 1;
                    } else {
                        assert!(ov.is_disjoint(&hv), "{name}");
                        floating += 1;
                    }
                }
            }
        }
    }
    assert!(shells >= 5, "{shells} LoD3 shells in 80");
    assert!(holes >= 50 && welded > 0 && recessed > 0 && floating > 0, "{holes} {welded} {recessed} {floating}");
    assert!(panes > 0, "windows in parts: frames with panes");
}

#[test]
fn every_role_in_every_split_and_every_kind_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let card = generate(dir.path(), 400, 5);
    let faces = ["empty_wall", "floor", "flat_roof", "sloped_roof", "opening", "window"];
    let edges = ["pillar", "beam", "railing", "diagonal_brace", "pipe", "null"];
    for split in ["train", "val", "test"] {
        let s = &card["per_split"][split];
        for r in faces {
            assert!(s["face_roles"][r].as_u64().unwrap_or(0) > 0, "{split}: no {r} face");
        }
        for r in edges {
            assert!(s["edge_roles"][r].as_u64().unwrap_or(0) > 0, "{split}: no {r} edge");
        }
    }
    let kinds = |k: &str| -> BTreeMap<String, u64> {
        card[k].as_object().unwrap().iter().map(|(a, b)| (a.clone(), b.as_u64().unwrap())).collect()
    };
    for f in proxybuild::dataset::generator::FOOTPRINTS {
        assert!(kinds("footprints").contains_key(f), "footprint {f} never drawn");
    }
    for r in proxybuild::dataset::generator::ROOFS {
        assert!(kinds("roofs").contains_key(r), "roof {r} never drawn");
    }
    for f in proxybuild::dataset::generator::FACADES {
        assert!(kinds("facades").contains_key(f), "facade {f} never drawn");
    }
    for x in ["lod3_openings", "terrace"] {
        assert!(kinds("extras").contains_key(x), "{x} never drawn");
    }
}

#[test]
fn same_seed_same_bytes() {
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    generate(a.path(), 30, 9);
    generate(b.path(), 30, 9);
    generate(c.path(), 30, 10);
    // A shell is NAME.obj, or NAME.city.json where a face has holes.
    let read = |d: &Path, f: &str| {
        std::fs::read(d.join(f))
            .or_else(|_| std::fs::read(d.join(f.replace(".obj", ".city.json"))))
            .unwrap_or_else(|e| panic!("{f}: {e}"))
    };
    for f in ["card.json", "train/b00000.obj", "train/b00007.labels.json", "test/b00029.obj"] {
        assert_eq!(read(a.path(), f), read(b.path(), f), "{f}");
    }
    assert_ne!(read(a.path(), "train/b00000.obj"), read(c.path(), "train/b00000.obj"));
    // A building does not depend on how many are generated.
    let d = tempfile::tempdir().unwrap();
    generate(d.path(), 10, 9);
    assert_eq!(read(a.path(), "train/b00003.obj"), read(d.path(), "train/b00003.obj"));
}

/// `up auto` (`shell::up`) on generated buildings, Z up as generated and turned Y up as most
/// modelling tools export them: a Z-up building is never turned (the one mistake that would
/// break a shell that was right), and a good share of Y-up ones are found (the detector is
/// cautious: 40% here; the rest stay Z up, with the info diagnostic saying so).
#[test]
fn the_up_axis_is_found_on_generated_buildings_or_z_is_assumed() {
    use glam::DVec3;
    use proxybuild::shell::{UpAxis, up};
    let (mut found_y, n) = (0, 600);
    for i in 0..n {
        let (s, t) = proxybuild::dataset::generator::generate(4, i);
        let rings: Vec<Vec<Vec<u32>>> = s.faces.iter().map(|r| vec![r.clone()]).collect();
        let z = up::detect(&s.points, &rings);
        assert_eq!(
            z.axis,
            UpAxis::Z,
            "b{i} ({} plan, {} roof): a Z-up building is never turned: {z:?}",
            t.footprint,
            t.roof
        );
        let y_up: Vec<DVec3> = s.points.iter().map(|p| DVec3::new(p.x, p.z, -p.y)).collect();
        found_y += usize::from(up::detect(&y_up, &rings).axis == UpAxis::Y);
    }
    eprintln!("up auto: {found_y} of {n} Y-up buildings found Y up, 0 of {n} Z-up ones turned");
    assert!(found_y * 10 >= n * 3, "{found_y} of {n}");
}

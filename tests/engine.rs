//! The engine's incremental rebuilds equal fresh builds exactly — GLB bytes and diagnostics —
//! over random edit sequences of a shipped example; a one-pin edit recomputes only a few slots;
//! the encoder runs only when the shell changes.

mod common;

use std::path::{Path, PathBuf};

use common::shared_data;

use proxybuild::engine::{Engine, Outcome, Settings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

fn engine() -> Engine {
    Engine::shipped(Settings::default()).expect("shipped engine")
}

fn fresh(e: &mut Engine, path: &Path, text: &str) -> Outcome {
    e.forget(path);
    e.compute(path, text)
}

fn same(inc: &Outcome, full: &Outcome, what: &str) {
    assert_eq!(inc.diagnostics, full.diagnostics, "diagnostics differ after {what}");
    assert_eq!(inc.glb.is_some(), full.glb.is_some(), "build state differs after {what}");
    if let (Some(a), Some(b)) = (&inc.glb, &full.glb) {
        assert!(a == b, "GLB bytes differ after {what} ({} vs {} bytes)", a.len(), b.len());
    }
}

/// A random edit of the recipe's body (the header lines stay).
fn edit(
    rng: &mut ChaCha8Rng,
    lines: &mut Vec<String>,
    faces: usize,
    edges: usize,
    windows: &[String],
    near: &[usize],
) -> String {
    let face = rng.random_range(0..faces);
    let edge = rng.random_range(0..edges);
    let line = match rng.random_range(0..13) {
        // An edge beside a window: members there decide whether its shutters fit.
        11 | 12 if !near.is_empty() => format!(
            "edge {} = {}",
            near[rng.random_range(0..near.len())],
            ["pipe", "pillar", "null", "beam"][rng.random_range(0..4)]
        ),
        0 => format!("window.head_profile = {}", ["flat", "arched", "pointed"][rng.random_range(0..3)]),
        1 => format!("window.recess_depth_m = {:.2}", rng.random_range(0.05..0.4)),
        2 => format!("face {face} = {}", ["window", "empty_wall", "opening", "floor"][rng.random_range(0..4)]),
        3 => format!("edge {edge} = {}", ["pillar", "beam", "null", "diagonal_brace", "pipe"][rng.random_range(0..5)]),
        4 => format!("face {face} asset = \"{}\"", windows[rng.random_range(0..windows.len())]),
        5 => format!("face {face} window.recess_depth_m = {:.2}", rng.random_range(0.05..0.4)),
        6 => format!("beam.width_m = {:.2}", rng.random_range(0.1..0.3)),
        7 => format!(
            "style \"{}\"",
            [
                "a medieval house with classic half-timbered walls",
                "a modern glass office",
                "a brick warehouse with steel beams"
            ][rng.random_range(0..3)]
        ),
        8 => "fase 3 = window".to_string(), // a typo: no build (taken out again by the caller)
        // Another level of detail (the last statement wins): nothing of the last build is reused.
        10 if rng.random_bool(0.3) => format!("detail {}", ["low", "medium", "high"][rng.random_range(0..3)]),
        9 if rng.random_bool(0.5) => format!(
            "{} = {}",
            ["window.colour", "opening.colour", "empty_wall.colour", "window.shutter_colour"][rng.random_range(0..4)],
            ["red", "\"#2a4b8d\"", "none", "navy_blue"][rng.random_range(0..4)]
        ),
        _ => {
            // Remove a body line.
            if lines.len() > 4 {
                let i = rng.random_range(4..lines.len());
                let l = lines.remove(i);
                return format!("removed '{l}'");
            }
            return "nothing".into();
        }
    };
    lines.push(line.clone());
    line
}

#[test]
fn incremental_rebuilds_equal_fresh_builds_over_random_edits() {
    // The half-timbered house (members everywhere) and the round tower (windows with shutters).
    random_edits("timber_house.proxy", 0..3, "");
    random_edits("round_tower.proxy", 3..5, "");
}

/// At `detail high` the surfaces' trim (ridge caps, gutters, plinths) is placed after every slot,
/// against everything placed: an incremental build must still equal a fresh one.
#[test]
fn incremental_rebuilds_equal_fresh_builds_at_high_detail() {
    random_edits("timber_house.proxy", 5..7, "detail high\n");
}

fn random_edits(name: &str, seeds: std::ops::Range<u64>, header: &str) {
    let path = example(name);
    let base = header.to_string() + &std::fs::read_to_string(&path).unwrap();
    let mut inc = engine();
    let mut full = engine();
    let first = inc.compute(&path, &base);
    assert!(first.encoder_ran, "the first computation runs the encoder");
    assert_eq!(first.errors(), 0, "{:?}", first.diagnostics);
    let loaded = first.loaded.clone().unwrap();
    let (faces, edges) = (loaded.shell.faces.len(), loaded.shell.edges.len());
    let windows: Vec<String> = inc.lib.for_role("window").map(|(_, a)| a.id.clone()).collect();
    // Edges of the faces around the placed windows.
    let mut near: Vec<usize> = Vec::new();
    for s in first.building.as_ref().unwrap().slots.iter().filter(|s| s.role == "window" && s.asset.is_some()) {
        for &e in &loaded.shell.faces[s.id].edges {
            for &f in &loaded.shell.edges[e as usize].faces {
                near.extend(loaded.shell.faces[f as usize].edges.iter().map(|&x| x as usize));
            }
        }
    }
    near.sort_unstable();
    near.dedup();
    let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
    let (mut reused, mut recomputed) = (0usize, 0usize);
    for seed in seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for step in 0..25 {
            let what = edit(&mut rng, &mut lines, faces, edges, &windows, &near);
            let text = lines.join("\n") + "\n";
            let a = inc.compute(&path, &text);
            assert!(!a.encoder_ran, "the shell did not change: the encoder must not run ({what})");
            let b = fresh(&mut full, &path, &text);
            same(&a, &b, &format!("{name} seed {seed} step {step}: {what}"));
            if what.starts_with("fase") {
                assert!(a.glb.is_none(), "a recipe with an error is not built");
                lines.pop();
            }
            if let Some(bd) = &a.building {
                reused += bd.reused;
                recomputed += bd.recomputed;
            }
        }
    }
    assert!(
        reused > 4 * recomputed,
        "incremental builds should mostly reuse slots: {reused} reused, {recomputed} recomputed"
    );
}

#[test]
fn a_one_pin_edit_recomputes_only_the_slots_it_touches() {
    let path = example("timber_house.proxy");
    let base = std::fs::read_to_string(&path).unwrap();
    let mut e = engine();
    let first = e.compute(&path, &base);
    let b0 = first.building.clone().unwrap();
    let total = b0.slots.len();
    assert_eq!(b0.recomputed, total, "a first build places every slot");
    let window = b0.slots.iter().find(|s| s.role == "window" && s.asset.is_some()).unwrap().id;
    let text = format!("{base}face {window} window.recess_depth_m = 0.3\n");
    let o = e.compute(&path, &text);
    let b = o.building.clone().unwrap();
    assert!(b.recomputed >= 1 && b.recomputed * 20 < total, "one pin recomputed {} of {total} slots", b.recomputed);
    let theta = &o.attrs.as_ref().unwrap().slots.iter().find(|s| s.id == window && s.role == "window").unwrap().theta_i;
    assert_eq!(theta.get("recess_depth_m"), Some(&proxybuild::params::ParamValue::Number(0.3)));
    let recess = |b: &proxybuild::instantiate::Building| {
        b.components
            .iter()
            .find(|c| c.slot == window && c.role == "window")
            .unwrap()
            .theta
            .get("recess_depth_m")
            .cloned()
    };
    assert_ne!(recess(&b), recess(&b0), "the pinned window was rebuilt with the deeper recess its asset allows");
    eprintln!("TIMINGS {:?} {:?}", o.timings_ms, b.timings_ms);
    // Same text again: nothing to recompute.
    let again = e.compute(&path, &text);
    assert_eq!(again.building.unwrap().recomputed, 0);
    same(&o, &fresh(&mut engine(), &path, &text), "the pin");
}

#[test]
fn the_encoder_runs_again_only_when_the_shell_changes() {
    let dir = tempfile::tempdir().unwrap();
    let shell = dir.path().join("house.obj");
    std::fs::copy(example("house.obj"), &shell).unwrap();
    let recipe = dir.path().join("house.proxy");
    let text = "shell \"house.obj\"\nstyle \"a modern house\"\n";
    let mut e = engine();
    assert!(e.compute(&recipe, text).encoder_ran);
    assert!(!e.compute(&recipe, &format!("{text}window.head_profile = arched\n")).encoder_ran);
    // Rewritten by another tool (a different file under the same name).
    std::fs::copy(example("timber_house.obj"), &shell).unwrap();
    let o = e.compute(&recipe, text);
    assert!(o.encoder_ran, "a changed shell is loaded and predicted again");
    same(&o, &fresh(&mut engine(), &recipe, text), "the shell change");
    // Gone: a diagnostic on the shell line; back: clean again.
    std::fs::remove_file(&shell).unwrap();
    let gone = e.compute(&recipe, text);
    assert_eq!(
        gone.diagnostics.iter().map(|d| (d.code, d.span.line)).collect::<Vec<_>>(),
        vec![("shell-not-found", 1)]
    );
    assert!(gone.glb.is_none());
    std::fs::copy(example("house.obj"), &shell).unwrap();
    assert_eq!(e.compute(&recipe, text).errors(), 0);
}

#[test]
fn shells_outside_the_workspace_and_oversized_recipes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    std::fs::create_dir(&ws).unwrap();
    std::fs::copy(example("house.obj"), dir.path().join("house.obj")).unwrap();
    let recipe = ws.join("r.proxy");
    let mut e = engine();
    let o = e.compute(&recipe, "shell \"../house.obj\"\n");
    assert_eq!(o.diagnostics.iter().map(|d| d.code).collect::<Vec<_>>(), vec!["shell-outside-workspace"]);
    // A symbolic link inside pointing outside is outside too.
    std::os::unix::fs::symlink(dir.path().join("house.obj"), ws.join("link.obj")).unwrap();
    let o = e.compute(&recipe, "shell \"link.obj\"\n");
    assert_eq!(o.diagnostics.iter().map(|d| d.code).collect::<Vec<_>>(), vec!["shell-outside-workspace"]);
    let mut open = Engine::shipped(Settings { allow_outside_shells: true, ..Settings::default() }).unwrap();
    assert_eq!(open.compute(&recipe, "shell \"../house.obj\"\n").errors(), 0);
    let big = "# padding\n".repeat(200_000);
    assert_eq!(e.compute(&recipe, &big).diagnostics[0].code, "recipe-too-large");
}

#[test]
fn model_diagnostics_land_on_the_statement_that_caused_them() {
    let path = example("arcade_hall.proxy");
    let base = std::fs::read_to_string(&path).unwrap();
    let mut e = engine();
    let o = e.compute(&path, &base);
    let shell_line = o.header.shell.as_ref().unwrap().span.line;
    let d = o.diagnostics.iter().find(|d| !d.slots.is_empty()).expect("arcade_hall has infeasible slots");
    let slot = d.slots[0].clone();
    assert_eq!(d.span.line, shell_line, "no statement names {slot}: on the shell line");
    // Name the slot in an override: the diagnostic moves to that line.
    let (kind, id) = proxybuild::engine::parse_slot(&slot).unwrap();
    let role = o.building.as_ref().unwrap().slots.iter().find(|s| s.kind == kind && s.id == id).unwrap().role.clone();
    let text = format!("{base}{} {id} = {role}\n", kind.name());
    let line = text.lines().count();
    let o2 = e.compute(&path, &text);
    let moved = o2.diagnostics.iter().find(|x| x.slots == vec![slot.clone()]).expect("still reported");
    assert_eq!(moved.span.line, line, "{moved:?}");
    assert!(moved.related.iter().any(|(s, _)| s.line == shell_line));
}

#[test]
fn shutters_open_on_the_wall_where_it_has_room() {
    let path = example("round_tower.proxy");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut e = engine();
    let b = e.compute(&path, &text).building.unwrap();
    let windows: Vec<&proxybuild::instantiate::Component> =
        b.components.iter().filter(|c| c.role == "window").collect();
    let with: Vec<&&proxybuild::instantiate::Component> = windows.iter().filter(|c| c.instances.len() == 2).collect();
    let dropped = windows
        .iter()
        .filter(|c| c.theta.get("shutters") == Some(&proxybuild::params::ParamValue::Bool(false)))
        .count();
    assert!(with.len() >= 10, "{} of {} windows have shutters", with.len(), windows.len());
    assert_eq!(with.len() + dropped, windows.len(), "each window has its shutters or says they were dropped");
    assert_eq!(b.ncr, 1.0, "shutters collide with nothing: {:?}", b.colliding);
    // The leaves stand beside the opening, on the wall: wider than the window's own boxes.
    let c = with[0];
    let span = |boxes: &[proxybuild::library::mesh::Obb]| {
        boxes.iter().flat_map(|o| o.corners()).map(|p| p.x).fold(f32::MIN, f32::max)
            - boxes.iter().flat_map(|o| o.corners()).map(|p| p.x).fold(f32::MAX, f32::min)
    };
    let window_only: Vec<_> = b.meshes[c.instances[0].mesh].boxes.clone();
    let leaves: Vec<_> = b.meshes[c.instances[1].mesh].boxes.clone();
    assert_eq!(leaves.len(), 2);
    assert!(span(&leaves) > 1.9 * span(&window_only), "two half-width leaves either side");
    // A style without shutters: none.
    let plain = e.compute(&path, &text.replace("whitewashed mediterranean", "modern minimalist")).building.unwrap();
    assert!(plain.components.iter().filter(|c| c.role == "window").all(|c| c.instances.len() == 1));
}

/// A member added beside a window takes its shutters away, and the incremental rebuild sees it.
#[test]
fn a_member_beside_a_window_drops_its_shutters_incrementally_too() {
    let path = example("round_tower.proxy");
    let base = std::fs::read_to_string(&path).unwrap();
    let mut inc = engine();
    let mut full = engine();
    let first = inc.compute(&path, &base);
    let (b, loaded) = (first.building.clone().unwrap(), first.loaded.clone().unwrap());
    let shuttered: Vec<usize> =
        b.components.iter().filter(|c| c.role == "window" && c.instances.len() == 2).map(|c| c.slot).collect();
    let mut dropped = 0;
    'windows: for &f in shuttered.iter().take(4) {
        for &e in &loaded.shell.faces[f].edges {
            for &n in &loaded.shell.edges[e as usize].faces {
                for &x in &loaded.shell.faces[n as usize].edges {
                    if loaded.shell.faces[f].edges.contains(&x) {
                        continue; // the window's own boundary: already in its key
                    }
                    let text = format!("{base}edge {x} = pipe\n");
                    let a = inc.compute(&path, &text);
                    let fresh = {
                        full.forget(&path);
                        full.compute(&path, &text)
                    };
                    same(&a, &fresh, &format!("edge {x} = pipe beside face {f}"));
                    let window = fresh
                        .building
                        .as_ref()
                        .unwrap()
                        .components
                        .iter()
                        .find(|c| c.slot == f && c.role == "window")
                        .map(|c| c.instances.len());
                    if window == Some(1) {
                        dropped += 1;
                        continue 'windows;
                    }
                }
            }
        }
    }
    assert!(dropped >= 1, "a pipe beside a shuttered window should take its shutters away");
}

/// A recipe on a raw real LoD2 building (coarse walls, one polygon each) gets windows with no
/// manual step: `partition auto` cuts the walls before the proxy is predicted. Every building of
/// the polygonal 3D BAG, Den Haag and Zurich files (the multi-LoD file's triangulated LoD2.2 is
/// merged back into polygons first); windows on all but one in 400 of the wall faces that are at
/// least 3 m wide and 2.5 m tall and not slivers (481 of 482 today; issue 15's target is all),
/// gables and walls clipped by a roof line included; NCR ≥ 99.5%. Sheds and poles, with no such
/// wall, are left whole.
#[test]
fn raw_real_lod2_buildings_get_windows_without_a_manual_step() {
    use proxybuild::dataset::partition::Partitioned;
    let dir = tempfile::tempdir().unwrap();
    let data = shared_data().join("cityjson");
    let mut e = Engine::shipped(Settings { allow_outside_shells: true, ..Default::default() }).unwrap();
    let (mut buildings, mut walls, mut bare, mut components, mut colliding) = (0, 0, 0, 0, 0);
    let (mut cells, mut taken) = (0, 0);
    for file in [
        "3dbag_b2.city.json",
        "3dbag_v21_workshop_sample.city.json",
        "3dbag_multi_lod_10buildings.city.json",
        "denhaag_random_5.city.jsonl",
        "zurich_subset_lod2.city.json",
    ] {
        let path = data.join(file);
        for raw in proxybuild::shell::load(&path, &Default::default()).unwrap() {
            let object = raw.object.clone().unwrap();
            let recipe = dir.path().join("r.proxy");
            let text = format!("shell \"{}\"\nobject \"{object}\"\nstyle \"a dutch brick house\"\n", path.display());
            let o = e.compute(&recipe, &text);
            let (Some(b), Some(l)) = (&o.building, &o.loaded) else {
                panic!("{object}: no building: {:?}", o.diagnostics)
            };
            let g = proxybuild::graph::build(&raw);
            // The wall faces that can hold a window: 3 × 2.5 m at least and not a sliver.
            let big: Vec<(usize, &proxybuild::graph::FaceMetric)> = g
                .faces
                .iter()
                .enumerate()
                .filter(|(_, m)| {
                    m.normal.z.abs() <= 0.17
                        && m.width_u >= 3.0
                        && m.height_v >= 2.5
                        && m.area >= 0.4 * m.width_u * m.height_v
                })
                .collect();
            if big.is_empty() {
                continue; // a shed or a pole: nothing to cut
            }
            let Partitioned::Cut(cut) = l.partition else {
                panic!("{object}: a coarse shell is cut: {:?}", l.partition)
            };
            cells += cut.windows;
            taken +=
                b.slots.iter().filter(|r| r.kind == proxybuild::recipe::SlotKind::Face && r.role == "window").count();
            assert!(o.diagnostics.iter().any(|d| d.code == "partitioned"), "{object}: the cut is reported");
            buildings += 1;
            components += b.components.iter().filter(|c| !c.boxes.is_empty()).count();
            colliding += b.colliding.len();
            // The placed windows' faces, in the cut shell.
            let windows: Vec<&proxybuild::graph::FaceMetric> = b
                .components
                .iter()
                .filter(|c| c.role == "window" && c.kind == proxybuild::recipe::SlotKind::Face)
                .map(|c| &l.graph.faces[c.slot])
                .collect();
            // The cut shell is in the raw shell's place: compare in world coordinates.
            let shift = l.shell.origin - raw.origin;
            for (fi, m) in big {
                walls += 1;
                let on_it = windows.iter().any(|w| {
                    let p = w.centre + shift - m.origin;
                    w.normal.dot(m.normal) > 0.999
                        && p.dot(m.normal).abs() < 0.05
                        && (0.0..=m.width_u).contains(&p.dot(m.u))
                        && (0.0..=m.height_v).contains(&p.dot(m.v))
                });
                if !on_it {
                    eprintln!("{object}: wall face {} ({:.1} × {:.1} m) has no window", fi, m.width_u, m.height_v);
                    // What the cut made of it: every piece in its plane, its role and size.
                    for (ci, c) in l.graph.faces.iter().enumerate() {
                        let p = c.centre + shift - m.origin;
                        if c.normal.dot(m.normal) > 0.999 && p.dot(m.normal).abs() < 0.05 {
                            let r = b.slots.iter().find(|r| r.kind == proxybuild::recipe::SlotKind::Face && r.id == ci);
                            eprintln!(
                                "  cut face {ci}: {:.2} × {:.2} m at v {:.2}: {:?} {:.2?}",
                                c.width_u,
                                c.height_v,
                                p.dot(m.v),
                                r.map(|r| (&r.role, &r.state)),
                                l.pred.face[ci]
                            );
                        }
                    }
                    bare += 1;
                }
            }
        }
    }
    let ncr = 1.0 - colliding as f64 / components.max(1) as f64;
    assert!(buildings >= 70 && walls >= 450, "{buildings} buildings, {walls} walls");
    eprintln!(
        "{buildings} buildings, {walls} walls, {bare} without a window, NCR {ncr}; {taken} windows in {cells} cut window cells"
    );
    assert!(ncr >= 0.995, "NCR {ncr} over {components} components");
    assert!(bare * 400 <= walls, "{bare} of {walls} walls have no window");
}

/// A shell without metric scale and with another up axis — the hand-made house written Y-up in
/// centimetres, or normalised to a unit box — builds like the house itself once the recipe says
/// `up y` and `scale 0.01` (or `height`); a scale of 0 is a warning on its line and the rest is
/// still built.
#[test]
fn up_scale_and_height_make_a_foreign_mesh_the_house() {
    let dir = tempfile::tempdir().unwrap();
    let obj = std::fs::read_to_string(example("house.obj")).unwrap();
    let rewrite = |f: &dyn Fn([f64; 3]) -> [f64; 3]| -> String {
        obj.lines()
            .map(|l| match l.strip_prefix("v ") {
                Some(rest) => {
                    let c: Vec<f64> = rest.split_whitespace().map(|x| x.parse().unwrap()).collect();
                    let p = f([c[0], c[1], c[2]]);
                    format!("v {} {} {}\n", p[0], p[1], p[2])
                }
                None => format!("{l}\n"),
            })
            .collect()
    };
    // Z-up metres → Y-up centimetres: (x, y, z) → 100 (x, z, −y).
    std::fs::write(dir.path().join("house_cm_y.obj"), rewrite(&|[x, y, z]| [100.0 * x, 100.0 * z, -100.0 * y]))
        .unwrap();
    // Normalised so that its height (5 m) is 1.
    std::fs::write(dir.path().join("house_unit.obj"), rewrite(&|[x, y, z]| [x / 5.0, y / 5.0, z / 5.0])).unwrap();
    std::fs::copy(example("house.obj"), dir.path().join("house.obj")).unwrap();
    let mut e = engine();
    let recipe = dir.path().join("r.proxy");
    let style = "style \"a medieval house with small arched windows\"\n";
    let roles = |o: &Outcome| -> Vec<(u64, String)> {
        let b = o.building.as_ref().unwrap_or_else(|| panic!("{:?}", o.diagnostics));
        b.slots.iter().map(|s| (s.id as u64, s.role.clone())).collect()
    };
    let house = e.compute(&recipe, &format!("shell \"house.obj\"\n{style}"));
    let cm_y = e.compute(&recipe, &format!("shell \"house_cm_y.obj\" up y\nscale 0.01\n{style}"));
    let unit = e.compute(&recipe, &format!("shell \"house_unit.obj\"\nheight 5\n{style}"));
    assert!(roles(&house).iter().filter(|(_, r)| r == "window").count() >= 4, "{:?}", roles(&house));
    assert_eq!(roles(&cm_y), roles(&house), "Y-up centimetres, said so");
    assert_eq!(roles(&unit), roles(&house), "a unit box, given its height");
    // Unsaid, `up auto` finds the house Y up from its shape (ground at the bottom, roof slopes on
    // top) and says so on the shell line.
    let unsaid = e.compute(&recipe, &format!("shell \"house_cm_y.obj\"\nscale 0.01\n{style}"));
    assert_eq!(roles(&unsaid), roles(&house), "Y up found from the shape");
    let d = unsaid.diagnostics.iter().find(|d| d.code == "up-axis").expect("an up-axis info");
    assert_eq!((d.span.line, d.severity), (1, proxybuild::recipe::check::Severity::Info), "{}", d.message);
    assert!(d.message.contains("says Y"), "{}", d.message);
    assert!(!house.diagnostics.iter().any(|d| d.code == "up-axis"), "a clear Z-up shell needs no word");
    // `up z` keeps the mesh on its side, 600 m tall: its own faces get other roles than the
    // house's (compared uncut, as a 600 m slab would be cut into thousands of cells).
    let off = "partition off\n";
    let side = e.compute(&recipe, &format!("shell \"house_cm_y.obj\" up z\n{style}{off}"));
    let house_off = e.compute(&recipe, &format!("shell \"house.obj\"\n{style}{off}"));
    assert_ne!(roles(&side), roles(&house_off));
    assert!(!side.diagnostics.iter().any(|d| d.code == "up-axis"), "said, so nothing to say");
    // A scale of 0: a warning on its line, the house still built as it is.
    let zero = e.compute(&recipe, &format!("shell \"house.obj\"\nscale 0\n{style}"));
    let d = zero.diagnostics.iter().find(|d| d.code == "bad-value").expect("a diagnostic for scale 0");
    assert_eq!((d.span.line, d.severity), (2, proxybuild::recipe::check::Severity::Warning));
    assert_eq!(roles(&zero), roles(&house));
}

/// The style text sets the facade rhythm coarse walls are cut to (issue 15): a style's storey and
/// bay, phrases such as "many small windows" or "wide shop fronts", and the recipe's own
/// `partition storey M bay M` over both; the `partitioned` diagnostic says which sizes and why.
#[test]
fn the_style_text_sets_where_coarse_walls_are_cut() {
    let dir = tempfile::tempdir().unwrap();
    let path = shared_data().join("cityjson/3dbag_b2.city.json");
    let mut e = Engine::shipped(Settings { allow_outside_shells: true, ..Default::default() }).unwrap();
    let recipe = dir.path().join("r.proxy");
    let mut cut = |style: &str, extra: &str| -> (usize, f64, String) {
        let text = format!(
            "shell \"{}\"\nobject \"NL.IMBAG.Pand.0503100000028341-0\"\nstyle \"{style}\"\n{extra}",
            path.display()
        );
        let o = e.compute(&recipe, &text);
        let l = o.loaded.as_ref().unwrap_or_else(|| panic!("{:?}", o.diagnostics));
        let proxybuild::dataset::partition::Partitioned::Cut(r) = &l.partition else { panic!("{:?}", l.partition) };
        // The mean width of the window faces the cut made.
        let window = proxybuild::roles::RoleTable::shipped().face_index("window").unwrap();
        let windows: Vec<f64> = l
            .pred
            .face_roles()
            .iter()
            .zip(&l.graph.faces)
            .filter(|(r, _)| **r == window)
            .map(|(_, m)| m.width_u)
            .collect();
        let mean = windows.iter().sum::<f64>() / windows.len().max(1) as f64;
        let d = o.diagnostics.iter().find(|d| d.code == "partitioned").expect("the cut is reported");
        (r.windows, mean, d.message.clone())
    };
    let (plain, plain_w, msg) = cut("a house", "");
    assert!(msg.contains("bays of 3.0 m") && msg.contains("the defaults"), "{msg}");
    let (small, _, msg) = cut("a house with many small windows", "");
    assert!(small > plain, "many small windows: {small} against {plain}");
    assert!(msg.contains("\"many small windows\"") && msg.contains("bays of 2.0 m"), "{msg}");
    let (shops, shops_w, msg) = cut("a row of shops with wide shop fronts", "");
    assert!(shops < plain && shops_w > plain_w * 1.5, "shop fronts: {shops} windows {shops_w:.2} m wide");
    assert!(msg.contains("\"wide shop fronts\""), "{msg}");
    let (_, _, msg) = cut("a gothic church", "");
    assert!(msg.contains("storeys of 4.2 m") && msg.contains("style 'gothic'"), "{msg}");
    // The recipe's own sizes win over the text's (the window proportions still come from it).
    let (pinned, _, msg) = cut("a house with many small windows", "partition storey 3 bay 3\n");
    assert!(pinned < small, "{msg}");
    assert!(msg.contains("bays of 3.0 m") && msg.contains("the recipe's sizes"), "{msg}");
    // A storey count: the eaves height over it; proportions scale the style's rhythm.
    let (one, _, msg) = cut("a single-storey house", "");
    assert!(msg.contains("1 storeys") && msg.contains("\"single storey\""), "{msg}");
    let (three, _, msg) = cut("a three-storey house", "");
    assert!(msg.contains("3 storeys"), "{msg}");
    assert!(three > one, "three storeys have more windows than one: {three} against {one}");
    let (_, wide_w, msg) = cut("a house with broad arched windows", "");
    assert!(wide_w > plain_w * 1.2, "broad windows: {wide_w:.2} m against {plain_w:.2} m ({msg})");
    assert!(msg.contains("\"broad arched windows\""), "{msg}");
}

/// What the rules did not understand is said on the style line (an `info`), and the style's
/// hover lists the words that set each role's values and those that matched nothing.
#[test]
fn the_style_line_says_which_words_matched_nothing() {
    let mut e = engine();
    let path = example("house.proxy");
    let text = "shell \"house.obj\"\nstyle \"a cosy victorian house with blue shutters\"\n";
    let o = e.compute(&path, text);
    let d: Vec<_> = o.diagnostics.iter().filter(|d| d.code == "style-unmatched").collect();
    assert_eq!(d.len(), 1, "{:?}", o.diagnostics);
    assert_eq!(d[0].span.line, 2);
    assert!(d[0].message.starts_with("'cosy' matched nothing"), "{}", d[0].message);
    assert_eq!(o.attrs.as_ref().unwrap().unmatched, vec!["cosy".to_string()]);
    let (_, hover) = proxybuild::daemon::ide::hover(&e, &o, 2, 8).expect("a hover on the style");
    assert!(hover.contains("window.shutter_colour = #2f5d8a from \"blue shutters\""), "{hover}");
    assert!(hover.contains("Matched nothing: 'cosy'"), "{hover}");
    // Every word understood: no diagnostic.
    let o = e.compute(&path, "shell \"house.obj\"\nstyle \"a victorian house with blue shutters\"\n");
    assert!(o.diagnostics.iter().all(|d| d.code != "style-unmatched"), "{:?}", o.diagnostics);
    // A word the lexicon lacks, answered by the semantic fallback: the style and the modifier it
    // is nearest to, said in the hover, and not reported as matched nothing.
    let o = e.compute(&path, "shell \"house.obj\"\nstyle \"a timberframe house in bavaria\"\n");
    assert!(o.diagnostics.iter().all(|d| d.code != "style-unmatched"), "{:?}", o.diagnostics);
    let a = o.attrs.as_ref().unwrap();
    assert_eq!(a.theta_r["window"].style, "alpine chalet");
    assert!(a.theta_r["beam"].active && a.theta_r["diagonal_brace"].active);
    let (_, hover) = proxybuild::daemon::ide::hover(&e, &o, 2, 8).expect("a hover on the style");
    assert!(hover.contains("from \"bavaria\" (nearest: \"bavarian\", 0.81)"), "{hover}");
    assert!(hover.contains("from \"timberframe\" (nearest: \"timber frame\", 0.92)"), "{hover}");
}

#[test]
fn a_large_partitioned_block_rebuilds_a_pin_incrementally_and_equal_to_fresh() {
    // The 3,472-slot block of `bench --lsp` (examples/zurich_block.proxy), on the shared fixture.
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(shared_data().join("cityjson/zurich_subset_lod2.city.json"), dir.path().join("z.city.json")).unwrap();
    let example = std::fs::read_to_string(example("zurich_block.proxy")).unwrap();
    let body: String = example
        .lines()
        .filter(|l| !l.starts_with("shell ") && !l.starts_with("output "))
        .map(|l| format!("{l}\n"))
        .collect();
    let base = format!("shell \"z.city.json\"\noutput \"out/z.glb\"\n{body}");
    let path = dir.path().join("z.proxy");
    let mut e = engine();
    let first = e.compute(&path, &base);
    let b0 = first.building.clone().unwrap_or_else(|| panic!("{:?}", first.diagnostics));
    assert!(b0.slots.len() > 3000, "{} slots", b0.slots.len());
    let windows: Vec<usize> =
        b0.slots.iter().filter(|s| s.role == "window" && s.asset.is_some()).map(|s| s.id).collect();
    // Its ten storeys of small windows (2.6 m storeys, 1.6 m bays, "many small windows") are
    // windows on every storey: each window cell the cut made is a placed window, but for at most
    // one in 400, as the raw-LoD2 test allows (235 of 684 while the cells were smaller than any
    // window the network was trained on; 684 with the epoch-119 weights, 683 with epoch 139's, 684 with
    // epoch 143's, trained on knee walls: short top bands with small windows).
    let Some(proxybuild::dataset::partition::Partitioned::Cut(cut)) = first.loaded.as_ref().map(|l| l.partition) else {
        panic!("the block is cut")
    };
    assert!(
        windows.len() * 400 >= cut.windows * 399 && cut.windows > 600,
        "{} windows in {} window cells",
        windows.len(),
        cut.windows
    );
    let mut text = base.clone();
    for (k, w) in windows.iter().step_by(windows.len() / 3).take(3).enumerate() {
        text += &format!("face {w} window.recess_depth_m = {:.2}\n", 0.1 + 0.05 * k as f64);
        let mut o = e.compute_staged(&path, &text);
        let b = o.building.clone().unwrap();
        assert!(b.recomputed >= 1 && b.recomputed * 100 < b.slots.len(), "pin {k} recomputed {}", b.recomputed);
        assert!(o.glb.is_none() && o.glb_pending, "staged: the GLB comes after the diagnostics");
        e.assemble(&mut o);
        same(&o, &fresh(&mut engine(), &path, &text), &format!("pin {k} on the block"));
    }
}

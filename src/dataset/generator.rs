//! The procedural building generator: pre-partitioned building shells with exact role labels.
//! Each building is drawn from its own seeded stream (seed, index), so a building does not depend
//! on how many others are generated. Pure: returns [`LabelledShell`]s and what was drawn.

use glam::{DQuat, DVec2, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::facade::{Insert, levels, partition};
use super::labelled::{Builder, LabelledShell};
use crate::num::Clamp;

/// What was drawn for one building (for the card and for tests).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Traits {
    pub footprint: &'static str,
    pub roof: &'static str,
    pub storeys: usize,
    pub storey_height: f64,
    /// The knee wall above the top storey (0 without): the short band under the eaves.
    pub knee_wall_m: f64,
    pub facade: &'static str,
    pub extras: Vec<&'static str>,
}

pub const FOOTPRINTS: [&str; 10] =
    ["rect", "L", "T", "U", "courtyard", "orthogonal", "polygon", "round", "curved", "part"];
pub const ROOFS: [&str; 9] =
    ["flat", "flat_parapet", "flat_terrace", "shed", "gable", "hip", "mansard", "vault", "pyramid"];
/// What `Traits::extras` can list.
pub const EXTRAS: [&str; 19] = [
    "balconies",
    "porch",
    "pipes",
    "roof_windows",
    "dormers",
    "setback",
    "ledges",
    "triangulated",
    "gaps",
    "extra_vertices",
    "eaves",
    "no_ground",
    "projection",
    "fragments",
    "canopies",
    "lod3_openings",
    "terrace",
    "oculi",
    "knee_walls",
];
pub const FACADES: [&str; 6] = ["windows", "shop", "arcade", "half_timbered", "coarse", "strips"];

/// Generate building `index` of the dataset with `seed`. A building the loader would change
/// (split a T-junction, drop a face) is drawn again from the next stream, so every file reads
/// back exactly as labelled; the last of 8 draws is kept whatever it is.
pub fn generate(seed: u64, index: usize) -> (LabelledShell, Traits) {
    let mut last = None;
    for attempt in 0..8u64 {
        let (shell, traits) = draw(seed, index, attempt);
        if reads_back_unchanged(&shell) {
            return (shell, traits);
        }
        tracing::debug!("b{index:05}: draw {attempt} would be changed by the loader; drawing again");
        last = Some((shell, traits));
    }
    last.unwrap_or_else(|| draw(seed, index, 8))
}

/// Whether the loader reads the shell back with the same faces, no T-junction split, nothing
/// dropped; triangles it merges back into polygons (`shell::merge`: a triangulated shell's faces)
/// must all carry the polygon's role, since the labels reach a merged face through its first one.
fn reads_back_unchanged(s: &LabelledShell) -> bool {
    s.read_back().is_some_and(|sh| {
        let merged: usize = sh.faces.iter().map(|f| f.merged.len()).sum();
        tracing::debug!(
            "{}: read back with {} T-junction splits, {} dropped, {} + {} merged faces of {}",
            s.name,
            sh.tjunction_splits,
            sh.dropped.len(),
            sh.faces.len(),
            merged,
            s.faces.len()
        );
        sh.tjunction_splits == 0
            && sh.dropped.is_empty()
            && sh.faces.len() + merged == s.faces.len()
            && sh.faces.iter().all(|f| {
                let role = s.labels.faces.get(f.input_index);
                f.merged.iter().all(|&m| s.labels.faces.get(m) == role)
            })
            && (merged == 0 || {
                // Merging may leave out a polygon's diagonals, never a labelled edge (a beam
                // between two coplanar panels of one material).
                let loaded: std::collections::HashSet<[u32; 2]> = sh
                    .edges
                    .iter()
                    .map(|e| {
                        let (a, b) = (sh.input_vertex[e.v[0] as usize], sh.input_vertex[e.v[1] as usize]);
                        [a.min(b), a.max(b)]
                    })
                    .collect();
                s.labels.edges.iter().all(|e| e.role == "null" || loaded.contains(&e.v))
            })
    })
}

fn draw(seed: u64, index: usize, attempt: u64) -> (LabelledShell, Traits) {
    let stream = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    let mut rng = ChaCha8Rng::seed_from_u64(stream ^ attempt.wrapping_mul(0xA076_1D64_78BD_642F));
    let name = format!("b{index:05}");
    let mut g = Gen::draw(&mut rng);
    // Drawn from a stream of its own, so the buildings without a knee wall stay as they were.
    g.knee = g.draw_knee(&mut ChaCha8Rng::seed_from_u64(stream ^ attempt ^ 0x6B6E_6565_5F77_616C));
    let mut b = Builder::default();
    b.weld_margin = Some(1.5);
    g.build(&mut b, &mut rng);
    // Real shells are rarely this tidy: some have gaps where a wall piece or a window is
    // missing, many carry extra vertices along their edges.
    if rng.random_bool(0.2) {
        let n = rng.random_range(1..4);
        b.drop_faces(&mut rng, n, &["empty_wall", "window"]);
        g.note("gaps");
    }
    if rng.random_bool(0.3) {
        b.split_edges(&mut rng, 0.25);
        g.note("extra_vertices");
    }
    let traits = g.traits();
    // The loader's tolerance is 1e-4 × the bounding-box diagonal *after* the rotation below; use
    // the largest that any rotation about Z can give, so the shell is split at least as finely.
    let (lo, hi) = b.bounds();
    let c = (lo + hi) * 0.5;
    let r = b.max_plan_distance(c);
    let tol = 1e-4 * (8.0 * r * r + (hi.z - lo.z).powi(2)).sqrt();
    let mut shell = b.finish(&name, tol);
    // Place it: any rotation about Z, anywhere near the origin, optional sub-millimetre jitter.
    let rot = DQuat::from_rotation_z(rng.random_range(0.0..std::f64::consts::TAU));
    let shift =
        DVec3::new(rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0), rng.random_range(-2.0..5.0));
    // At most a tenth of the weld tolerance, so jitter never brings two vertices together.
    let jitter = if rng.random_bool(0.3) { (0.1 * tol).min(5e-4) } else { 0.0 };
    for p in &mut shell.points {
        let j =
            DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * jitter;
        *p = rot * *p + shift + j;
    }
    (shell, traits)
}

/// The drawn parameters of one building.
struct Gen {
    footprint: &'static str,
    /// Counter-clockwise outer ring; a courtyard's inner ring (clockwise) in `court`.
    ring: Vec<DVec2>,
    court: Option<Vec<DVec2>>,
    roof: &'static str,
    facade: &'static str,
    storeys: usize,
    storey_h: f64,
    /// A knee wall: a band this high above the top storey, and the sill and the gap above its
    /// small windows (see [`Gen::draw_knee`]).
    knee: Option<Knee>,
    bay_w: f64,
    pitch: f64,
    drain: DVec2,
    win: (f64, f64, f64),
    balcony: bool,
    porch: bool,
    roof_windows: bool,
    /// A stacked upper volume (flat-roofed plans): a smaller one on star-shaped plans, or a
    /// rectangle stepped back on some sides only (ledges).
    setback: Option<Setback>,
    dormers: bool,
    triangulated: bool,
    /// Roof planes in coplanar pieces, as 3D BAG's LoD2.2 cuts them where other parts meet them.
    fragments: bool,
    /// Roof eaves standing out past the walls (rectangular plans with pitched roofs).
    overhang: Option<Overhang>,
    /// No ground face (open at the bottom, as many real LoD2 parts are).
    no_ground: bool,
    /// The rectangle's front steps out over its middle (an eight-corner plan).
    projection: bool,
    /// Canopies (flat-roof slabs in front of plain walls, over shop fronts and oriels) on some walls.
    canopies: bool,
    /// Windows and doors as their own polygons in holes of one wall polygon (LoD3).
    lod3: Option<Lod3>,
    /// A terraced block: a rectangle 60–250 m long.
    terrace: bool,
    /// The extras actually built (a balcony needs a bay that takes its door, …).
    built: std::cell::RefCell<std::collections::BTreeSet<&'static str>>,
}

/// A knee wall: its height above the top storey, and the sill and top gap of its windows.
#[derive(Debug, Clone, Copy)]
struct Knee {
    height: f64,
    sill: f64,
    gap: f64,
}

/// LoD3 openings, as CityGML 3.0 filling surfaces and CityJSON LoD3 windows are: the wall is one
/// polygon with a hole (or, for a door on the ground, a notch) per opening, and the opening is
/// its own polygon: in the wall's plane on the hole's ring, recessed `depth` behind it with
/// reveal faces joining it to the hole, or floating `gap` inside the hole, not joined at all.
#[derive(Debug, Clone, Copy)]
struct Lod3 {
    depth: f64,
    gap: Option<f64>,
    /// The share of windows with a round (semicircular) head, and its segment count.
    arched: f64,
    segments: usize,
    /// The share of windows that are round (an oculus: a circle on the window's cell, its
    /// lower half's reveals facing up), its segment count, and whether a side (not a corner)
    /// lies at its foot.
    oculus: f64,
    oculus_segments: usize,
    flat_foot: bool,
    /// Openings drawn in parts, as many real LoD3 models draw them: a frame ring around panes.
    parts: Option<super::window_parts::Parts>,
}

/// How a pitched roof stands out past its walls. The roof is lifted `lift` above the wall tops
/// (the walls' top edges are free, under the roof, as in real LoD2 shells), and its eaves reach
/// `eave` out in plan: in the roof's own planes, or as `kick` strips at their own angle.
#[derive(Debug, Clone, Copy)]
struct Overhang {
    eave: f64,
    /// How far the roof reaches past the gable walls (gable and shed roofs, plane eaves only).
    rake: f64,
    lift: f64,
    kick: Option<f64>,
}

/// An upper volume standing on the lower one's roof: its plan `inner` (corner k of the plan
/// moved in), its storeys, and how far the ledges (the lower roof around it, one strip per side
/// that steps back) stand out past the walls below.
#[derive(Debug, Clone)]
struct Setback {
    inner: Vec<DVec2>,
    upper: usize,
    project: f64,
    /// Stepped back on some sides only (a rectangle's ledges), not all round.
    ledges: bool,
}

/// Ledges on a rectangle: each side steps back 0.4–2.2 m with even odds (at least one does),
/// 1–4 storeys up; half of them stand out 0.05–0.4 m past the walls below, whose top edges are
/// then free, as in Zürich's LoD2.
fn ledges(ring: &[DVec2], rng: &mut ChaCha8Rng) -> Setback {
    let (w, d) = (ring[1].x - ring[0].x, ring[3].y - ring[0].y);
    // Side k steps back across the plan's depth (k even) or width (k odd), by at most a quarter of it.
    let most = |k: usize| (if k.is_multiple_of(2) { d } else { w } / 4.0).clamped(0.5, 2.2);
    let mut inset: Vec<f64> =
        (0..4).map(|k| if rng.random_bool(0.5) { rng.random_range(0.4..most(k)) } else { 0.0 }).collect();
    if inset.iter().all(|&x| x == 0.0) {
        let k = rng.random_range(0..4);
        inset[k] = rng.random_range(0.4..most(k));
    }
    let (x0, x1, y0, y1) = (ring[0].x + inset[3], ring[1].x - inset[1], ring[0].y + inset[0], ring[3].y - inset[2]);
    Setback {
        inner: pts(&[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]),
        upper: rng.random_range(1..5),
        project: if rng.random_bool(0.5) { rng.random_range(0.05..0.4) } else { 0.0 },
        ledges: true,
    }
}

/// A convex planar polygon cut into pieces by `cuts` straight chords between points on its
/// edges, each through the largest piece so far: half of them between any two edges, half
/// snipping a corner off as a triangle (down to a few centimetres), as 3D BAG's slivers are.
fn fragments(ring: &[DVec3], cuts: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<DVec3>> {
    let area = |p: &Vec<DVec3>| crate::geom::ring_area_vector2(p).length();
    let mut pieces = vec![ring.to_vec()];
    for _ in 0..cuts {
        let Some(i) = (0..pieces.len()).max_by(|&a, &b| area(&pieces[a]).total_cmp(&area(&pieces[b]))) else {
            break;
        };
        let p = pieces.swap_remove(i);
        let n = p.len();
        let e1 = rng.random_range(0..n);
        let (x, y, e1, e2) = if rng.random_bool(0.5) {
            // A corner triangle: near the end of edge e1 and the start of the next one.
            let e2 = (e1 + 1) % n;
            let (x, y) = (
                p[e1].lerp(p[e2], rng.random_range(0.55..0.98)),
                p[e2].lerp(p[(e2 + 1) % n], rng.random_range(0.02..0.45)),
            );
            if e2 > e1 { (x, y, e1, e2) } else { (y, x, e2, e1) }
        } else {
            let e2 = (e1 + rng.random_range(1..n)) % n;
            let (e1, e2) = (e1.min(e2), e1.max(e2));
            (
                p[e1].lerp(p[(e1 + 1) % n], rng.random_range(0.15..0.85)),
                p[e2].lerp(p[(e2 + 1) % n], rng.random_range(0.15..0.85)),
                e1,
                e2,
            )
        };
        let mut a = vec![x];
        a.extend_from_slice(&p[e1 + 1..=e2]);
        a.push(y);
        let mut b = vec![y];
        b.extend_from_slice(&p[e2 + 1..]);
        b.extend_from_slice(&p[..=e1]);
        b.push(x);
        pieces.push(a);
        pieces.push(b);
    }
    pieces
}

fn rect(w: f64, d: f64) -> Vec<DVec2> {
    vec![
        DVec2::new(-w / 2.0, -d / 2.0),
        DVec2::new(w / 2.0, -d / 2.0),
        DVec2::new(w / 2.0, d / 2.0),
        DVec2::new(-w / 2.0, d / 2.0),
    ]
}

fn pts(v: &[(f64, f64)]) -> Vec<DVec2> {
    v.iter().map(|&(x, y)| DVec2::new(x, y)).collect()
}

/// One wall of a plan: from plan point `p` to `q` (outside on the right), from height `z0` up to
/// its top, given as a profile of (u, z) points from the far end back to the near end; `front`
/// when it is the street front (doors and shop windows on the ground floor).
struct Wall<'a> {
    p: DVec2,
    q: DVec2,
    top: &'a [DVec2],
    front: bool,
    z0: f64,
}

impl Gen {
    fn draw(rng: &mut ChaCha8Rng) -> Gen {
        // Rectangles (the only plans with pitched roofs here) are 30%, the other plans share the rest.
        // Small building parts (dormers, chimneys, kiosks that real data keeps as objects of
        // their own) are 6%.
        let footprint = if rng.random_bool(0.06) {
            "part"
        } else if rng.random_bool(0.35) {
            "rect"
        } else {
            FOOTPRINTS[rng.random_range(1..FOOTPRINTS.len() - 1)]
        };
        // A terraced block (one rectangle in eight): 60–250 m of houses in a row.
        let terrace = footprint == "rect" && rng.random_bool(0.12);
        let (w, d) = if footprint == "part" {
            let w: f64 = rng.random_range(1.2..5.0);
            (w, rng.random_range(1.0..w.max(1.1)))
        } else if terrace {
            (rng.random_range(60.0..250.0), rng.random_range(9.0..16.0))
        } else {
            let w: f64 = rng.random_range(8.0..40.0);
            (w, rng.random_range(6.0f64..w.clamped(6.5, 25.0)))
        };
        let mut court = None;
        let ring = match footprint {
            "rect" | "part" => rect(w, d),
            "L" => {
                let (a, b) = (w * rng.random_range(0.35..0.6), d * rng.random_range(0.35..0.6));
                pts(&[(0.0, 0.0), (w, 0.0), (w, b), (a, b), (a, d + 6.0), (0.0, d + 6.0)])
            }
            "T" => {
                let s = w * rng.random_range(0.25..0.4);
                let x0 = (w - s) / 2.0;
                pts(&[
                    (0.0, 0.0),
                    (w, 0.0),
                    (w, d * 0.5),
                    (x0 + s, d * 0.5),
                    (x0 + s, d + 5.0),
                    (x0, d + 5.0),
                    (x0, d * 0.5),
                    (0.0, d * 0.5),
                ])
            }
            "U" => {
                let a = w * rng.random_range(0.25..0.33);
                let depth = d + rng.random_range(4.0..10.0);
                pts(&[
                    (0.0, 0.0),
                    (w, 0.0),
                    (w, depth),
                    (w - a, depth),
                    (w - a, d * 0.5),
                    (a, d * 0.5),
                    (a, depth),
                    (0.0, depth),
                ])
            }
            "courtyard" => {
                let (w, d) = (w.max(18.0), d.max(16.0));
                let (iw, id) = (w - 2.0 * rng.random_range(6.0..8.0), d - 2.0 * rng.random_range(6.0..7.0));
                court = Some(rect(iw, id).into_iter().rev().collect());
                rect(w, d)
            }
            "orthogonal" => {
                // A rectangle with notched corners.
                let mut v = Vec::new();
                let corners = rect(w, d);
                for (k, c) in corners.iter().enumerate() {
                    let prev = corners[(k + 3) % 4];
                    let next = corners[(k + 1) % 4];
                    if rng.random_bool(0.6) {
                        let (nx, ny) = (rng.random_range(2.0..w / 3.0), rng.random_range(2.0..d / 3.0));
                        let to_prev = (prev - *c).normalize();
                        let to_next = (next - *c).normalize();
                        let (sa, sb) = if k % 2 == 0 { (ny, nx) } else { (nx, ny) };
                        v.push(*c + to_prev * sa);
                        v.push(*c + to_prev * sa + to_next * sb);
                        v.push(*c + to_next * sb);
                    } else {
                        v.push(*c);
                    }
                }
                v
            }
            "polygon" => {
                let n = rng.random_range(5..9);
                let r = w / 2.0;
                let mut angles: Vec<f64> = (0..n)
                    .map(|k| (k as f64 + rng.random_range(0.15..0.85)) * std::f64::consts::TAU / n as f64)
                    .collect();
                angles.sort_by(f64::total_cmp);
                angles.iter().map(|a| DVec2::new(a.cos(), a.sin()) * r * rng.random_range(0.75..1.0)).collect()
            }
            "round" => {
                // 16–40 segments, about 2.5 m each where the radius allows.
                let r = (w / 2.0).min(15.0);
                let n = ((std::f64::consts::TAU * r / rng.random_range(2.0..3.0)).round() as usize).clamped(16, 40);
                (0..n).map(|k| DVec2::from_angle(k as f64 * std::f64::consts::TAU / n as f64) * r).collect()
            }
            _ => {
                // "curved": a rectangle whose front bulges out in an arc.
                let mut v = vec![DVec2::new(-w / 2.0, -d / 2.0)];
                let n = rng.random_range(8..17);
                let bulge = rng.random_range(1.5..w / 4.0);
                for k in 1..n {
                    let t = k as f64 / n as f64;
                    v.push(DVec2::new(-w / 2.0 + w * t, -d / 2.0 - bulge * (std::f64::consts::PI * t).sin()));
                }
                v.extend([DVec2::new(w / 2.0, -d / 2.0), DVec2::new(w / 2.0, d / 2.0), DVec2::new(-w / 2.0, d / 2.0)]);
                v
            }
        };
        let roof = match footprint {
            "rect" if rng.random_bool(0.75) => {
                ["shed", "gable", "gable", "gable", "hip", "hip", "mansard", "vault", "pyramid"][rng.random_range(0..9)]
            }
            "part" => ["flat", "shed", "gable", "gable", "hip", "vault"][rng.random_range(0..6)],
            // Cones and pyramids on star-shaped plans; one tilted plane on the compound plans.
            "polygon" | "round" if rng.random_bool(0.35) => "pyramid",
            "L" | "T" | "U" | "courtyard" | "orthogonal" | "curved" if rng.random_bool(0.2) => "shed",
            _ => ["flat", "flat", "flat_parapet", "flat_terrace"][rng.random_range(0..4)],
        };
        let part = footprint == "part";
        // A shallow projection (0.3–1 m) over the middle of a long flat-roofed front.
        let projection = footprint == "rect" && roof.starts_with("flat") && w >= 14.0 && rng.random_bool(0.35);
        let ring = if projection {
            let (half, depth) = (w * rng.random_range(0.15..0.3), rng.random_range(0.3..1.0));
            let y = -d / 2.0;
            pts(&[
                (-w / 2.0, y),
                (-half, y),
                (-half, y - depth),
                (half, y - depth),
                (half, y),
                (w / 2.0, y),
                (w / 2.0, d / 2.0),
                (-w / 2.0, d / 2.0),
            ])
        } else {
            ring
        };
        let facade = match rng.random_range(0..100) {
            _ if part => "coarse",
            0..40 => "windows",
            40..50 => "shop",
            50..58 => "arcade",
            58..72 => "half_timbered",
            72..92 => "coarse",
            _ => "strips",
        };
        let storeys = if part {
            1
        } else if terrace {
            rng.random_range(2..6)
        } else if facade == "half_timbered" {
            rng.random_range(1..5)
        } else {
            rng.random_range(1..13)
        };
        let storey_h: f64 = if part { rng.random_range(1.0..3.0) } else { rng.random_range(2.6..4.5) };
        let sill: f64 = rng.random_range(0.7..1.0);
        let win_h = (storey_h - sill - 0.4).min(rng.random_range(1.1..1.9));
        // A fifth of the pitches are steep (60–75°), as on old town roofs.
        let pitch = if rng.random_bool(0.2) { rng.random_range(60f64..75.0) } else { rng.random_range(8f64..60.0) }
            .to_radians();
        // Flat roofs fall 0–3° for drainage; a shed on a compound plan is one plane at 8–25°.
        let fall = if roof == "shed" && !matches!(footprint, "rect" | "part") {
            rng.random_range(8f64..25.0)
        } else {
            rng.random_range(0f64..3.0)
        };
        let dir = DVec2::from_angle(rng.random_range(0.0..std::f64::consts::TAU));
        // At most 12 m from the plane's low edge to its high one.
        let extent = ring.iter().map(|p| p.dot(dir)).fold(f64::NEG_INFINITY, f64::max)
            - ring.iter().map(|p| p.dot(dir)).fold(f64::INFINITY, f64::min);
        let drain = dir * fall.to_radians().tan().min(12.0 / extent.max(1.0));
        // Ledges: the upper storeys of a flat-roofed rectangle step back on some sides (see `ledges`).
        let ledged =
            footprint == "rect" && roof.starts_with("flat") && storeys >= 2 && !projection && rng.random_bool(0.6);
        let roof = if ledged { "flat" } else { roof };
        let overhang = if ledged {
            None
        } else if footprint == "rect" && matches!(roof, "gable" | "shed" | "hip" | "mansard") && rng.random_bool(0.45) {
            let kick = roof == "mansard" || (roof != "shed" && rng.random_bool(0.3));
            let eave = if roof == "mansard" { rng.random_range(0.3..0.8) } else { rng.random_range(0.3..1.2) };
            Some(Overhang {
                eave,
                rake: if kick || rng.random_bool(0.4) { 0.0 } else { rng.random_range(0.2..eave) },
                lift: rng.random_range(0.1..0.5),
                kick: kick.then(|| rng.random_range(15f64..45.0).to_radians()),
            })
        } else if matches!(footprint, "rect" | "part") && roof == "flat" && !projection && rng.random_bool(0.3) {
            // A flat roof slab standing out past the walls (without a setback on it).
            let eave = if part { rng.random_range(0.1..0.5) } else { rng.random_range(0.3..1.5) };
            Some(Overhang { eave, rake: 0.0, lift: rng.random_range(0.1..0.4), kick: None })
        } else {
            None
        };
        let setback = if ledged {
            Some(ledges(&ring, rng))
        } else {
            let drawn = matches!(footprint, "rect" | "polygon" | "round" | "curved")
                && roof.starts_with("flat")
                && storeys >= 2
                && rng.random_bool(0.35);
            drawn.then(|| {
                let scale = rng.random_range(0.55..0.8);
                Setback {
                    inner: ring.iter().map(|p| *p * scale).collect(),
                    upper: rng.random_range(1..5),
                    project: 0.0,
                    ledges: false,
                }
            })
        };
        let triangulated = rng.random_bool(0.08);
        // LoD3 openings on two windowed facades in five. The gap of a floating opening is well
        // over the loader's weld tolerance (1e-4 of the diagonal) so it stays a gap.
        let lod3 = (matches!(facade, "windows" | "shop") && rng.random_bool(0.4)).then(|| {
            let r = ring.iter().map(|p| p.length()).fold(0.0, f64::max);
            let tol = 1e-4 * (8.0 * r * r + (storeys as f64 * storey_h + 12.0).powi(2)).sqrt();
            let (depth, gap) = match rng.random_range(0..100) {
                0..35 => (0.0, None),
                35..80 => (rng.random_range(0.05..0.5), None),
                _ => (rng.random_range(0.0..0.1), Some(rng.random_range(0.01..0.05f64).max(8.0 * tol))),
            };
            Lod3 {
                depth,
                gap,
                arched: if rng.random_bool(0.3) { rng.random_range(0.3..1.0) } else { 0.0 },
                segments: rng.random_range(4..17),
                oculus: if rng.random_bool(0.25) { rng.random_range(0.1..0.6) } else { 0.0 },
                oculus_segments: rng.random_range(8..41),
                flat_foot: rng.random_bool(0.5),
                parts: rng.random_bool(0.5).then(|| super::window_parts::Parts::draw(rng)),
            }
        });
        Gen {
            footprint,
            ring,
            court,
            roof,
            facade,
            storeys,
            storey_h,
            knee: None,
            bay_w: rng.random_range(2.4..4.5),
            pitch,
            drain,
            win: (rng.random_range(0.35..0.7), sill, win_h),
            balcony: storeys > 1 && rng.random_bool(0.3),
            // A porch stands on free posts (OBJ lines), which a LoD3 shell (CityJSON) cannot hold.
            porch: !part && lod3.is_none() && rng.random_bool(0.3),
            roof_windows: !part && matches!(roof, "shed" | "gable" | "hip" | "mansard") && rng.random_bool(0.35),
            setback,
            dormers: rng.random_bool(0.4),
            triangulated,
            fragments: !triangulated && rng.random_bool(0.5),
            overhang,
            no_ground: rng.random_bool(0.2),
            projection,
            canopies: !part && storeys >= 2 && rng.random_bool(0.35),
            lod3,
            terrace,
            built: Default::default(),
        }
    }

    fn traits(&self) -> Traits {
        let extras = self.built.borrow().iter().copied().collect();
        Traits {
            footprint: self.footprint,
            roof: self.roof,
            storeys: self.storeys,
            storey_height: self.storey_h,
            knee_wall_m: self.knee.map_or(0.0, |k| k.height),
            facade: self.facade,
            extras,
        }
    }

    fn note(&self, extra: &'static str) {
        self.built.borrow_mut().insert(extra);
    }

    /// Box dormers replace roof windows on steep gable roofs.
    fn dormer_roof(&self) -> bool {
        self.roof == "gable" && self.dormers && self.roof_windows && self.pitch >= 30f64.to_radians()
    }

    /// Whether the roof is one plane over the whole plan, drawn by [`Gen::flat_top`] (flat
    /// roofs and sheds on compound plans); otherwise it is a pitched roof on a rectangle, a cone
    /// or a pyramid, over walls whose tops are level at the eave.
    fn on_plane(&self) -> bool {
        self.roof.starts_with("flat") || (self.roof == "shed" && !matches!(self.footprint, "rect" | "part"))
    }

    /// The front wall (doors, shop fronts, arcades, porch): the longest side of the plan.
    fn front(&self) -> usize {
        let n = self.ring.len();
        (0..n)
            .max_by(|&a, &b| {
                (self.ring[(a + 1) % n] - self.ring[a])
                    .length()
                    .total_cmp(&(self.ring[(b + 1) % n] - self.ring[b]).length())
                    .then(b.cmp(&a))
            })
            .unwrap_or(0)
    }

    fn eave(&self) -> f64 {
        self.storeys as f64 * self.storey_h + self.knee.map_or(0.0, |k| k.height)
    }

    /// A knee wall on a quarter of the buildings (parts and terraces excepted): the walls rise
    /// 0.8–1.8 m above the top storey, as under the eaves of a real house or above a lower roof,
    /// and that short band holds small windows on a low sill (0.15–0.3 m, at least 0.25 m
    /// below its top), so a cut real wall's short top band reads as windows too.
    fn draw_knee(&self, rng: &mut ChaCha8Rng) -> Option<Knee> {
        if self.footprint == "part" || self.terrace || self.setback.is_some() || !rng.random_bool(0.25) {
            return None;
        }
        Some(Knee {
            height: rng.random_range(0.8..1.8),
            sill: rng.random_range(0.15..0.3),
            gap: rng.random_range(0.25..0.4),
        })
    }

    /// Height of the flat roof plane (with its drainage slope) above a plan point.
    fn flat_top(&self, p: DVec2) -> f64 {
        if self.setback.is_some() {
            return self.eave();
        }
        let lowest = self.ring.iter().map(|q| q.dot(self.drain)).fold(f64::INFINITY, f64::min);
        self.eave() + p.dot(self.drain) - lowest
    }

    fn build(&self, b: &mut Builder, rng: &mut ChaCha8Rng) {
        b.triangulate = self.triangulated;
        // Most triangulated meshes come from modelling tools, with materials.
        b.materials = self.triangulated && rng.random_bool(0.8);
        if self.terrace {
            self.note("terrace");
        }
        if self.knee.is_some() {
            self.note("knee_walls");
        }
        if self.triangulated {
            self.note("triangulated");
        }
        let h = self.eave();
        let mut rings = vec![self.ring.clone()];
        rings.extend(self.court.clone());
        // Ground: the footprint facing down (courtyards split into four hole-free strips).
        if self.no_ground {
            self.note("no_ground");
        } else {
            for piece in plan_pieces(&self.ring, self.court.as_deref()) {
                let ring: Vec<DVec3> = piece.iter().rev().map(|p| p.extend(0.0)).collect();
                b.face(&ring, "floor");
            }
        }
        let top_role = if self.roof == "shed" { "sloped_roof" } else { "flat_roof" };
        match self.roof {
            "pyramid" => self.pyramid(b, rng),
            _ if !self.on_plane() => self.pitched(b, rng),
            _ => {
                let top = |p: DVec2| self.flat_top(p);
                if let Some(sb) = &self.setback {
                    self.note(if sb.ledges { "ledges" } else { "setback" });
                    // The lower roof around the upper volume: a trapezoid on each side that steps
                    // back (a terrace ring all round, or ledges), standing `project` out past the
                    // walls below (at a corner between two ledges, out past both).
                    let inner = &sb.inner;
                    let n = self.ring.len();
                    let out = |k: usize| {
                        let d = (self.ring[(k + 1) % n] - self.ring[k]).normalize_or_zero();
                        DVec2::new(d.y, -d.x)
                    };
                    let steps = |k: usize| (inner[k] - self.ring[k]).dot(-out(k)) > 1e-6;
                    for k in 0..n {
                        if !steps(k) {
                            continue;
                        }
                        let (prev, next) = ((k + n - 1) % n, (k + 1) % n);
                        let corner =
                            |other: usize| (out(k) + if steps(other) { out(other) } else { DVec2::ZERO }) * sb.project;
                        let (a, c) = (self.ring[k] + corner(prev), self.ring[next] + corner(next));
                        b.face(&[a.extend(h), c.extend(h), inner[next].extend(h), inner[k].extend(h)], "flat_roof");
                    }
                    let h2 = h + sb.upper as f64 * self.storey_h;
                    for k in 0..n {
                        let (p, q) = (inner[k], inner[(k + 1) % n]);
                        let len = (q - p).length();
                        self.wall(
                            b,
                            rng,
                            Wall { p, q, top: &[DVec2::new(len, h2), DVec2::new(0.0, h2)], front: false, z0: h },
                        );
                        // Where the upper wall goes on in the lower one's plane, their seam is a
                        // storey line like any other: half-timbering has a beam on it.
                        if self.facade == "half_timbered" && !steps(k) {
                            b.label(p.extend(h), q.extend(h), "beam");
                        }
                    }
                    b.face(&inner.iter().map(|p| p.extend(h2)).collect::<Vec<_>>(), "flat_roof");
                } else if let (Some(ov), "flat") = (self.overhang, self.roof) {
                    // A flat roof slab standing out past the walls on all sides, lifted off them.
                    self.note("eaves");
                    let centre = (self.ring[0] + self.ring[2]) / 2.0;
                    let lid: Vec<DVec3> = self
                        .ring
                        .iter()
                        .map(|p| {
                            let q = *p + (*p - centre).signum() * ov.eave;
                            q.extend(top(q) + ov.lift)
                        })
                        .collect();
                    b.face(&lid, "flat_roof");
                } else {
                    for piece in plan_pieces(&self.ring, self.court.as_deref()) {
                        let ring: Vec<DVec3> = piece.iter().map(|p| p.extend(top(*p))).collect();
                        b.face(&ring, top_role);
                    }
                }
                for (ri, ring) in rings.iter().enumerate() {
                    for k in 0..ring.len() {
                        let (p, q) = (ring[k], ring[(k + 1) % ring.len()]);
                        let profile = vec![DVec2::new((q - p).length(), top(q)), DVec2::new(0.0, top(p))];
                        self.wall(b, rng, Wall { p, q, top: &profile, front: ri == 0 && k == self.front(), z0: 0.0 });
                        let (tp, tq) = (p.extend(top(p)), q.extend(top(q)));
                        match self.roof {
                            // A parapet (0.9 m) or a terrace's kerb (0.2 m) with a railing on top:
                            // the band makes a railed roof edge visible in the shell.
                            "flat_parapet" | "flat_terrace" => {
                                let up = DVec3::Z * if self.roof == "flat_parapet" { 0.9 } else { 0.2 };
                                b.face(&[tp, tq, tq + up, tp + up], "empty_wall");
                                b.label(tp + up, tq + up, "railing");
                            }
                            _ => {}
                        }
                    }
                }
            }
        }
        if self.projection {
            self.note("projection");
        }
        // Downpipes, from the eave to the ground, decided by geometry alone (a slot the style
        // switches on or off): down every real outer corner (convex, turning by 45° or more)
        // whose walls are both at least 1.2 m long, and along the walls in every inner corner
        // (a wing meeting the main wall, a notch, where a front steps out, a courtyard's corners).
        if self.footprint == "part" {
            return;
        }
        for (ri, ring) in rings.iter().enumerate() {
            let n = ring.len();
            // The outer ring runs counter-clockwise, a courtyard's clockwise: the building is on
            // the left of both, so a left turn is an outer corner and a right turn an inner one.
            let left = if (signed_area(ring) > 0.0) == (ri == 0) { 1.0 } else { -1.0 };
            for k in 0..n {
                let (p, c, q) = (ring[(k + n - 1) % n], ring[k], ring[(k + 1) % n]);
                let (d1, d2) = ((c - p).normalize_or_zero(), (q - c).normalize_or_zero());
                let turn = d1.perp_dot(d2) * left;
                let sharp = d1.dot(d2) <= std::f64::consts::FRAC_1_SQRT_2;
                let outer = turn > 0.0 && (c - p).length().min((q - c).length()) >= 1.2;
                if sharp && (outer || turn < 0.0) {
                    let top = if self.on_plane() { self.flat_top(c) } else { h };
                    b.label(c.extend(0.0), c.extend(top), "pipe");
                    self.note("pipes");
                }
            }
        }
    }

    /// Pitched roofs on a rectangular footprint: walls with their top profiles, then the slopes.
    /// With an overhang the roof is lifted off the wall tops and its eaves stand out past them.
    fn pitched(&self, b: &mut Builder, rng: &mut ChaCha8Rng) {
        let c = &self.ring;
        let h = self.eave();
        let (lx, ly) = ((c[1] - c[0]).length(), (c[3] - c[0]).length());
        let (ex, ey) = ((c[1] - c[0]) / lx, (c[3] - c[0]) / ly);
        let up = |p: DVec2, z: f64| p.extend(z);
        let t = self.pitch.tan();
        let ov = self.overhang.unwrap_or(Overhang { eave: 0.0, rake: 0.0, lift: 0.0, kick: None });
        if self.overhang.is_some() {
            self.note("eaves");
        }
        // Eaves in the roof's own planes reach out by `e` (across) and `r` (along the ridge).
        let (e, r) = if ov.kick.is_none() { (ov.eave, ov.rake) } else { (0.0, 0.0) };
        let lifted = h + ov.lift;
        // The plan corners of a gable or shed roof plane's outline, reaching past the walls.
        let rc = [c[0] - ey * e - ex * r, c[1] - ey * e + ex * r, c[2] + ey * e + ex * r, c[3] + ey * e - ex * r];
        let flat_walls = |b: &mut Builder, rng: &mut ChaCha8Rng| {
            for k in 0..4 {
                let (p, q) = (c[k], c[(k + 1) % 4]);
                self.wall(
                    b,
                    rng,
                    Wall { p, q, top: &[DVec2::new((q - p).length(), h), DVec2::new(0.0, h)], front: k == 0, z0: 0.0 },
                );
            }
        };
        match self.roof {
            "gable" => {
                // Roofs rise at most 12 m: steep pitches go on narrow buildings.
                let t = t.min(24.0 / ly);
                let (wall_apex, apex) = (h + ly / 2.0 * t, lifted + ly / 2.0 * t);
                let he = lifted - e * t;
                let (r0, r1) = ((rc[3] + rc[0]) / 2.0, (rc[1] + rc[2]) / 2.0);
                self.wall(
                    b,
                    rng,
                    Wall { p: c[0], q: c[1], top: &[DVec2::new(lx, h), DVec2::new(0.0, h)], front: true, z0: 0.0 },
                );
                self.wall(
                    b,
                    rng,
                    Wall {
                        p: c[1],
                        q: c[2],
                        top: &[DVec2::new(ly, h), DVec2::new(ly / 2.0, wall_apex), DVec2::new(0.0, h)],
                        front: false,
                        z0: 0.0,
                    },
                );
                self.wall(
                    b,
                    rng,
                    Wall { p: c[2], q: c[3], top: &[DVec2::new(lx, h), DVec2::new(0.0, h)], front: false, z0: 0.0 },
                );
                self.wall(
                    b,
                    rng,
                    Wall {
                        p: c[3],
                        q: c[0],
                        top: &[DVec2::new(ly, h), DVec2::new(ly / 2.0, wall_apex), DVec2::new(0.0, h)],
                        front: false,
                        z0: 0.0,
                    },
                );
                self.slope(b, rng, [up(rc[0], he), up(rc[1], he), up(r1, apex), up(r0, apex)]);
                self.slope(b, rng, [up(rc[2], he), up(rc[3], he), up(r0, apex), up(r1, apex)]);
                let eaves = [up(rc[0], he), up(rc[1], he), up(rc[2], he), up(rc[3], he)];
                self.kick_strips(b, &eaves, &[0, 2], false);
            }
            "shed" => {
                // Sheds stay low: at most 30°.
                let ts = t.min(30f64.to_radians().tan()).min(12.0 / ly);
                let high = h + ly * ts;
                let (lo_z, hi_z) = (lifted - e * ts, high + ov.lift + e * ts);
                self.wall(
                    b,
                    rng,
                    Wall { p: c[0], q: c[1], top: &[DVec2::new(lx, h), DVec2::new(0.0, h)], front: true, z0: 0.0 },
                );
                self.wall(
                    b,
                    rng,
                    Wall { p: c[1], q: c[2], top: &[DVec2::new(ly, high), DVec2::new(0.0, h)], front: false, z0: 0.0 },
                );
                self.wall(
                    b,
                    rng,
                    Wall {
                        p: c[2],
                        q: c[3],
                        top: &[DVec2::new(lx, high), DVec2::new(0.0, high)],
                        front: false,
                        z0: 0.0,
                    },
                );
                self.wall(
                    b,
                    rng,
                    Wall { p: c[3], q: c[0], top: &[DVec2::new(ly, h), DVec2::new(0.0, high)], front: false, z0: 0.0 },
                );
                self.slope(b, rng, [up(rc[0], lo_z), up(rc[1], lo_z), up(rc[2], hi_z), up(rc[3], hi_z)]);
            }
            "mansard" => {
                // Steep lower slopes (60–80°) up to a flat top.
                let steep = self.pitch.max(60f64.to_radians()).min(80f64.to_radians());
                let rise = (self.storey_h * 0.9).clamped(2.4, 3.4);
                let inset = (rise / steep.tan()).min(lx.min(ly) / 2.0 - 1.0).max(0.3);
                let centre = (c[0] + c[2]) / 2.0;
                let inner: Vec<DVec2> = c.iter().map(|p| *p + (centre - *p).signum() * inset).collect();
                let top = lifted + rise;
                flat_walls(b, rng);
                for k in 0..4 {
                    self.slope(
                        b,
                        rng,
                        [up(c[k], lifted), up(c[(k + 1) % 4], lifted), up(inner[(k + 1) % 4], top), up(inner[k], top)],
                    );
                }
                b.face(&inner.iter().map(|p| up(*p, top)).collect::<Vec<_>>(), "flat_roof");
                let eaves = [up(c[0], lifted), up(c[1], lifted), up(c[2], lifted), up(c[3], lifted)];
                self.kick_strips(b, &eaves, &[0, 1, 2, 3], true);
            }
            "vault" => {
                // A barrel vault across the shorter side: 6–14 flat segments of a circular arc
                // whose ends stand 40–85° steep; the end walls take the arc as their top.
                let (c, lx, ly) = if lx >= ly { (c.clone(), lx, ly) } else { (vec![c[1], c[2], c[3], c[0]], ly, lx) };
                let ey = (c[3] - c[0]) / ly;
                let n = rng.random_range(6..15);
                let alpha = (40.0 + (self.pitch.to_degrees() - 8.0) / 67.0 * 45.0).clamped(40.0, 85.0).to_radians();
                let rad = ly / 2.0 / alpha.sin();
                let arc: Vec<DVec2> = (0..=n)
                    .map(|k| {
                        let phi = -alpha + 2.0 * alpha * k as f64 / n as f64;
                        DVec2::new(ly / 2.0 + rad * phi.sin(), h + rad * (phi.cos() - alpha.cos()))
                    })
                    .collect();
                self.wall(
                    b,
                    rng,
                    Wall { p: c[0], q: c[1], top: &[DVec2::new(lx, h), DVec2::new(0.0, h)], front: true, z0: 0.0 },
                );
                self.wall(
                    b,
                    rng,
                    Wall {
                        p: c[1],
                        q: c[2],
                        top: &arc.iter().rev().copied().collect::<Vec<_>>(),
                        front: false,
                        z0: 0.0,
                    },
                );
                self.wall(
                    b,
                    rng,
                    Wall { p: c[2], q: c[3], top: &[DVec2::new(lx, h), DVec2::new(0.0, h)], front: false, z0: 0.0 },
                );
                self.wall(
                    b,
                    rng,
                    Wall {
                        p: c[3],
                        q: c[0],
                        top: &arc.iter().map(|a| DVec2::new(ly - a.x, a.y)).collect::<Vec<_>>(),
                        front: false,
                        z0: 0.0,
                    },
                );
                for k in 0..n {
                    let (a0, a1) = (arc[k], arc[k + 1]);
                    let slope = ((a1.y - a0.y) / (a1.x - a0.x)).atan().abs();
                    let role = if slope < 5f64.to_radians() { "flat_roof" } else { "sloped_roof" };
                    let at = |p: DVec2, a: DVec2| (p + ey * a.x).extend(a.y);
                    b.face(&[at(c[0], a0), at(c[1], a0), at(c[1], a1), at(c[0], a1)], role);
                }
            }
            _ => {
                // Hip: the ridge runs along the longer side; triangles at the short ends.
                let (c, lx, ly) = if lx >= ly { (c.clone(), lx, ly) } else { (vec![c[1], c[2], c[3], c[0]], ly, lx) };
                let t = t.min(24.0 / ly);
                let centre = (c[0] + c[2]) / 2.0;
                let rc: Vec<DVec2> = c.iter().map(|p| *p + (*p - centre).signum() * e).collect();
                let (lx2, ly2) = (lx + 2.0 * e, ly + 2.0 * e);
                let he = lifted - e * t;
                let apex = he + ly2 / 2.0 * t;
                let dir = (c[1] - c[0]) / lx;
                let inset = (ly2 / 2.0).min(lx2 / 2.0 - 0.5);
                let (r0, r1) = ((rc[3] + rc[0]) / 2.0 + dir * inset, (rc[1] + rc[2]) / 2.0 - dir * inset);
                for k in 0..4 {
                    let (p, q) = (c[k], c[(k + 1) % 4]);
                    self.wall(
                        b,
                        rng,
                        Wall {
                            p,
                            q,
                            top: &[DVec2::new((q - p).length(), h), DVec2::new(0.0, h)],
                            front: k == 0,
                            z0: 0.0,
                        },
                    );
                }
                self.slope(b, rng, [up(rc[0], he), up(rc[1], he), up(r1, apex), up(r0, apex)]);
                b.face(&[up(rc[1], he), up(rc[2], he), up(r1, apex)], "sloped_roof");
                self.slope(b, rng, [up(rc[2], he), up(rc[3], he), up(r0, apex), up(r1, apex)]);
                b.face(&[up(rc[3], he), up(rc[0], he), up(r0, apex)], "sloped_roof");
                let eaves = [up(rc[0], he), up(rc[1], he), up(rc[2], he), up(rc[3], he)];
                self.kick_strips(b, &eaves, &[0, 1, 2, 3], true);
            }
        }
    }

    /// Kicked eaves: a strip from each listed side of the roof's eave ring (counter-clockwise)
    /// reaching out and down at the overhang's own angle; at the corners the strips meet on a
    /// diagonal when all sides have one (`corners`), else they end square.
    fn kick_strips(&self, b: &mut Builder, eaves: &[DVec3; 4], sides: &[usize], corners: bool) {
        let Some(Overhang { eave, kick: Some(kick), .. }) = self.overhang else {
            return;
        };
        let out = |k: usize| {
            let d = (eaves[(k + 1) % 4] - eaves[k]).truncate().normalize();
            DVec2::new(d.y, -d.x)
        };
        let drop = DVec3::Z * (eave * kick.tan());
        for &k in sides {
            let (i0, i1) = (eaves[k], eaves[(k + 1) % 4]);
            let (n0, n1) =
                if corners { (out(k) + out((k + 3) % 4), out(k) + out((k + 1) % 4)) } else { (out(k), out(k)) };
            let (o0, o1) = (i0 + (n0 * eave).extend(0.0) - drop, i1 + (n1 * eave).extend(0.0) - drop);
            b.face(&[o0, o1, i1, i0], "sloped_roof");
        }
    }

    /// A pyramid (a cone on round plans) over a star-shaped plan centred on the origin: one
    /// triangle per wall up to the apex, the steepest at the drawn pitch (at most 60°).
    fn pyramid(&self, b: &mut Builder, rng: &mut ChaCha8Rng) {
        let h = self.eave();
        let n = self.ring.len();
        let d_min = (0..n)
            .map(|k| {
                let (p, q) = (self.ring[k], self.ring[(k + 1) % n]);
                ((q - p).perp_dot(-p) / (q - p).length()).abs()
            })
            .fold(f64::INFINITY, f64::min);
        let apex = DVec3::new(0.0, 0.0, h + (d_min * self.pitch.min(60f64.to_radians()).tan()).min(12.0));
        for k in 0..n {
            let (p, q) = (self.ring[k], self.ring[(k + 1) % n]);
            self.wall(
                b,
                rng,
                Wall {
                    p,
                    q,
                    top: &[DVec2::new((q - p).length(), h), DVec2::new(0.0, h)],
                    front: k == self.front(),
                    z0: 0.0,
                },
            );
            b.face(&[p.extend(h), q.extend(h), apex], "sloped_roof");
        }
    }

    /// A roof plane given as a quad (eave edge first); with roof windows it is partitioned.
    fn slope(&self, b: &mut Builder, rng: &mut ChaCha8Rng, q: [DVec3; 4]) {
        let u = q[1] - q[0];
        let len_u = u.length();
        let ud = u / len_u;
        let side = q[3] - q[0];
        let vdir = (side - ud * side.dot(ud)).normalize();
        let to2 = |p: DVec3| DVec2::new((p - q[0]).dot(ud), (p - q[0]).dot(vdir));
        let poly: Vec<DVec2> = q.iter().map(|p| to2(*p)).collect();
        if !self.roof_windows {
            if self.fragments {
                self.note("fragments");
                let cuts = rng.random_range(1..6);
                for piece in fragments(&q, cuts, rng) {
                    b.face(&piece, "sloped_roof");
                }
            } else {
                b.face(&q, "sloped_roof");
            }
            return;
        }
        let len_v = poly.iter().map(|p| p.y).fold(0.0, f64::max);
        let avoid: Vec<f64> = poly.iter().map(|p| p.x).collect();
        let us = levels(0.0, len_u, 0.0, len_u / (len_u / 3.5).round().max(1.0), 0.4, &avoid);
        let every = rng.random_range(1..3);
        let dormers = self.dormer_roof();
        // A dormer's front must be ≥ 1.3 m tall: the hole climbs that height up the slope.
        let rise = vdir.z.max(1e-3);
        let hole_h = (1.6 / rise).min(len_v * 0.6);
        let part = partition(&poly, us, vec![0.0, len_v], "sloped_roof", |_, i, _| {
            if i % every != 0 {
                Insert::Blank
            } else if dormers {
                Insert::Hole { width: 0.5, sill: len_v * 0.15, height: hole_h }
            } else {
                Insert::Window { width: 0.4, sill: len_v * 0.3, height: (len_v * 0.35).min(1.4) }
            }
        });
        let at = |c: DVec2| q[0] + ud * c.x + vdir * c.y;
        for p in &part.pieces {
            b.face(&p.ring.iter().map(|c| at(*c)).collect::<Vec<_>>(), p.role);
            if p.role == "window" {
                self.note("roof_windows");
            }
        }
        // Box dormers: a vertical front with a window, two cheeks and a flat roof close each hole.
        for (_, _, [a, c, bb, d], role) in &part.inserts {
            if *role != "hole" {
                continue;
            }
            let (l0, l1, u0, u1) =
                (at(DVec2::new(*a, *c)), at(DVec2::new(*bb, *c)), at(DVec2::new(*a, *d)), at(DVec2::new(*bb, *d)));
            let lift = DVec3::Z * (u0.z - l0.z);
            let (f0, f1) = (l0 + lift, l1 + lift);
            let (fw, fh) = ((l1 - l0).length(), lift.z);
            let front = [DVec2::ZERO, DVec2::new(fw, 0.0), DVec2::new(fw, fh), DVec2::new(0.0, fh)];
            let part = partition(&front, vec![0.0, fw], vec![0.0, fh], "empty_wall", |_, _, _| Insert::Window {
                width: 0.6,
                sill: 0.25,
                height: fh - 0.55,
            });
            for p in part.pieces {
                b.face(&p.ring.iter().map(|c| l0 + ud * c.x + DVec3::Z * c.y).collect::<Vec<_>>(), p.role);
            }
            b.face(&[l0, f0, u0], "empty_wall");
            b.face(&[l1, u1, f1], "empty_wall");
            b.face(&[f0, f1, u1, u0], "flat_roof");
            self.note("dormers");
        }
    }

    /// One wall (see [`Wall`]).
    fn wall(&self, b: &mut Builder, rng: &mut ChaCha8Rng, Wall { p, q, top, front, z0 }: Wall) {
        let len = (q - p).length();
        let front = front && z0 == 0.0;
        let dir = ((q - p) / len).extend(0.0);
        let normal = DVec3::new(dir.y, -dir.x, 0.0);
        let at = |c: DVec2| p.extend(0.0) + dir * c.x + DVec3::Z * c.y;
        let mut poly = vec![DVec2::new(0.0, z0), DVec2::new(len, z0)];
        poly.extend_from_slice(top);
        let zmax = poly.iter().map(|c| c.y).fold(0.0, f64::max);
        // The lowest point of the wall's top (canopies stay under it).
        let low_top = poly[2..].iter().map(|c| c.y).fold(zmax, f64::min);
        let coarse = matches!(self.facade, "coarse" | "strips");
        if coarse {
            let us = if self.facade == "strips" && len > 6.0 {
                let n = rng.random_range(2..6);
                let mut cuts: Vec<f64> =
                    (1..n).map(|k| len * k as f64 / n as f64 + rng.random_range(-0.3..0.3)).collect();
                cuts.insert(0, 0.0);
                cuts.push(len);
                cuts
            } else {
                vec![0.0, len]
            };
            // A canopy on a coarse wall: free in front of it (its inner edge inside the wall face,
            // touching nothing, as Zürich's are), or on a line the wall is cut at.
            let canopy = (self.canopies && len >= 2.2 && low_top - 0.6 > z0 + 2.4 && rng.random_bool(0.3)).then(|| {
                let w = rng.random_range(1.5..(len - 0.6).clamped(1.6, 9.5));
                let u0 = rng.random_range(0.3..(len - w - 0.3).max(0.31));
                (u0, (u0 + w).min(len - 0.3), rng.random_range(z0 + 2.4..low_top - 0.6), rng.random_bool(0.5))
            });
            let vs = match canopy {
                Some((_, _, z, true)) => vec![z0, z, zmax],
                _ => vec![z0, zmax],
            };
            let part = partition(&poly, us, vs, "empty_wall", |_, _, _| Insert::Blank);
            for piece in part.pieces {
                b.face(&piece.ring.iter().map(|c| at(*c)).collect::<Vec<_>>(), piece.role);
            }
            if let Some((u0, u1, z, _)) = canopy {
                self.canopy(b, rng, at(DVec2::new(u0, z)), at(DVec2::new(u1, z)), normal);
            }
            return;
        }
        let avoid_u: Vec<f64> = poly.iter().map(|c| c.x).collect();
        let avoid_v: Vec<f64> = poly.iter().map(|c| c.y).collect();
        let n_bays = (len / self.bay_w).round().max(1.0);
        let us = levels(0.0, len, 0.0, len / n_bays, 0.4, &avoid_u);
        let vs = levels(z0, zmax, 0.0, self.storey_h, 0.4, &avoid_v);
        let blank = rng.random_bool(0.12) && !front;
        let door_bay = (us.len() - 1) / 2;
        // Front doors 0.9–2.1 m wide (single and double leaves), 2.0–2.6 m tall.
        let (door_w, door_h) = (rng.random_range(0.9..2.1), rng.random_range(2.0..2.6));
        let (wf, sill, wh) = self.win;
        let balcony_wall = self.balcony && front;
        let h = self.storey_h;
        let facade = self.facade;
        let knee = self.knee;
        let part = partition(&poly, us, vs, "empty_wall", |j, i, cell| {
            let cw = cell[2] - cell[0];
            if blank {
                return Insert::Blank;
            }
            if j == 0 && z0 == 0.0 {
                if front && facade == "arcade" {
                    return Insert::Arch { pier: 0.3, height: 0.8 * h };
                }
                // Shop windows over a 0.5 m stallriser in every front bay but the door's.
                if front && facade == "shop" && cw > 2.0 && i != door_bay {
                    return Insert::Window { width: (cw - 0.6) / cw, sill: 0.5, height: 0.75 * h - 0.5 };
                }
                if front && i == door_bay {
                    return Insert::Door { width: door_w, height: door_h };
                }
            } else if j > 0 && balcony_wall && i % 2 == 1 {
                return Insert::Door { width: 0.9, height: 2.2 };
            }
            // The knee wall's short band under the eaves: a small window on a low sill.
            if let Some(k) = knee.filter(|_| j > 0 && cell[3] - cell[1] < 0.7 * h) {
                let height = cell[3] - cell[1] - k.sill - k.gap;
                return if height >= 0.35 { Insert::Window { width: wf, sill: k.sill, height } } else { Insert::Blank };
            }
            Insert::Window { width: wf, sill, height: wh }
        });
        let half_timber = facade == "half_timbered";
        // LoD3 walls are one polygon with holes instead of the partition's pieces.
        let lod3 = self.lod3.filter(|_| matches!(facade, "windows" | "shop"));
        if let Some(l3) = lod3 {
            self.lod3_wall(b, rng, &poly, &part, &at, normal, z0, l3);
        }
        for piece in part.pieces.iter().filter(|_| lod3.is_none()) {
            let r = &piece.ring;
            // Quads (full-cell strips, or top cells clipped by a sloping roof line) can be braced.
            let (lo, hi) =
                r.iter().fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(l, h), c| {
                    (l.min(*c), h.max(*c))
                });
            let (w, ht) = (hi.x - lo.x, hi.y - lo.y);
            if half_timber
                && piece.storey >= 1
                && piece.role == "empty_wall"
                && r.len() == 4
                && ht > 1.5
                && (0.3..3.0).contains(&w)
            {
                // A braced panel: two triangles, the diagonal a brace.
                let (a, c) = if (piece.bay + piece.storey) % 2 == 0 { (0, 2) } else { (1, 3) };
                b.face(&[at(r[a]), at(r[(a + 1) % 4]), at(r[c])], "empty_wall");
                b.face(&[at(r[c]), at(r[(c + 1) % 4]), at(r[a])], "empty_wall");
                b.label(at(r[a]), at(r[c]), "diagonal_brace");
            } else {
                b.face(&r.iter().map(|c| at(*c)).collect::<Vec<_>>(), piece.role);
            }
        }
        // Arcades: piers are pillars, the openings' heads beams.
        for (j, _, [a, c, bb, d], role) in &part.inserts {
            if *j == 0 && role == &"opening" && facade == "arcade" && front {
                b.label(at(DVec2::new(*a, *c)), at(DVec2::new(*a, *d)), "pillar");
                b.label(at(DVec2::new(*bb, *c)), at(DVec2::new(*bb, *d)), "pillar");
                b.label(at(DVec2::new(*a, *d)), at(DVec2::new(*bb, *d)), "beam");
            }
        }
        if half_timber {
            for &v in part.vs.iter().skip(1).take(part.vs.len().saturating_sub(2)) {
                b.label(at(DVec2::new(0.0, v)), at(DVec2::new(len, v)), "beam");
            }
            if let (Some(&v1), Some(&vt)) = (part.vs.get(1), part.vs.last()) {
                for &u in &part.us[1..part.us.len() - 1] {
                    b.label(at(DVec2::new(u, v1)), at(DVec2::new(u, vt)), "beam");
                }
            }
        }
        // A canopy over 1–3 bays on a storey line above the ground floor, in front of wall pieces
        // (never on a wall with balconies: a slab in front of a door is a balcony).
        let lines = part.vs.len().saturating_sub(2);
        if self.canopies && !balcony_wall && lines >= 1 && rng.random_bool(0.3) {
            let j = rng.random_range(1..=lines);
            let bays = part.us.len() - 1;
            let i0 = rng.random_range(0..bays);
            let i1 = (i0 + rng.random_range(1..4)).min(bays);
            let z = part.vs[j];
            if z > z0 && z < low_top - 0.5 {
                self.canopy(b, rng, at(DVec2::new(part.us[i0], z)), at(DVec2::new(part.us[i1], z)), normal);
            }
        }
        // Balconies: a slab in front of each balcony door, railings on its free edges.
        if balcony_wall {
            for (j, i, _, role) in &part.inserts {
                if *j >= 1 && role == &"opening" {
                    let (u0, u1, z) = (part.us[*i], part.us[*i + 1], part.vs[*j]);
                    let out = normal * 1.2;
                    let (a, c) = (at(DVec2::new(u0, z)), at(DVec2::new(u1, z)));
                    b.face(&[a, a + out, c + out, c], "floor");
                    b.label(a, a + out, "railing");
                    b.label(a + out, c + out, "railing");
                    b.label(c + out, c, "railing");
                    self.note("balconies");
                }
            }
        }
        // A porch: canopy over the door on two posts, with its floor.
        if self.porch && front && part.vs.len() > 2 && facade != "arcade" {
            let i = door_bay.min(part.us.len() - 2);
            let (u0, u1, z) = (part.us[i], part.us[i + 1], part.vs[1]);
            let out = normal * rng.random_range(1.5..2.5);
            let (a, c) = (at(DVec2::new(u0, 0.0)), at(DVec2::new(u1, 0.0)));
            let (ta, tc) = (at(DVec2::new(u0, z)), at(DVec2::new(u1, z)));
            b.face(&[a, a + out, c + out, c], "floor");
            b.face(&[ta, ta + out, tc + out, tc], "flat_roof");
            b.label(ta + out, tc + out, "beam");
            b.wire(a + out, ta + out, "pillar");
            b.wire(c + out, tc + out, "pillar");
            self.note("porch");
        }
    }

    /// A LoD3 wall: one polygon with a hole per window (a notch per door on the ground line), the
    /// openings as their own polygons (see [`Lod3`]); windows take a round head by `arched`.
    #[allow(clippy::too_many_arguments)]
    fn lod3_wall(
        &self,
        b: &mut Builder,
        rng: &mut ChaCha8Rng,
        poly: &[DVec2],
        part: &super::facade::Partition,
        at: &dyn Fn(DVec2) -> DVec3,
        normal: DVec3,
        z0: f64,
        l3: Lod3,
    ) {
        // Each opening's outline, counter-clockwise in (u, v) like the wall's.
        let mut outlines: Vec<(Vec<DVec2>, &'static str, bool)> = Vec::new();
        for (_, _, [u0, v0, u1, v1], role) in &part.inserts {
            if !matches!(*role, "window" | "opening") {
                continue;
            }
            let (w, h) = (u1 - u0, v1 - v0);
            let mut on_ground = *role == "opening" && (v0 - z0).abs() < 1e-9;
            // Most real ground-floor doors stand on a threshold or plinth 8–35 cm up: a hole.
            let v0 = if on_ground && rng.random_bool(0.6) {
                on_ground = false;
                v0 + rng.random_range(0.08..0.35)
            } else {
                *v0
            };
            let mut o = vec![DVec2::new(*u0, v0), DVec2::new(*u1, v0)];
            if *role == "window" && l3.oculus > 0.0 && rng.random_bool(l3.oculus) {
                // A round window: a circle on the cell's centre, as wide as the cell's shorter side.
                let (c, r) = (DVec2::new((u0 + u1) / 2.0, (v0 + v1) / 2.0), w.min(h) / 2.0);
                let n = l3.oculus_segments;
                let step = std::f64::consts::TAU / n as f64;
                let start = -std::f64::consts::FRAC_PI_2 + if l3.flat_foot { step / 2.0 } else { 0.0 };
                o = (0..n).map(|k| c + DVec2::from_angle(start + step * k as f64) * r).collect();
                self.note("oculi");
            } else if *role == "window" && h > w / 2.0 + 0.3 && rng.random_bool(l3.arched) {
                // A round head: a semicircle on the window's width, its top the window's.
                let (c, r) = (DVec2::new((u0 + u1) / 2.0, v1 - w / 2.0), w / 2.0);
                let n = l3.segments;
                for k in 0..=n {
                    let a = std::f64::consts::PI * k as f64 / n as f64;
                    o.push(c + DVec2::new(a.cos(), a.sin()) * r);
                }
            } else {
                o.extend([DVec2::new(*u1, *v1), DVec2::new(*u0, *v1)]);
            }
            outlines.push((o, role, on_ground));
        }
        // The wall: doors on the ground line notch its bottom edge (which runs from u = 0 to the
        // wall's length), windows and upper doors are holes (wound clockwise).
        let mut ring = vec![poly[0]];
        let mut notches: Vec<&Vec<DVec2>> = outlines.iter().filter(|o| o.2).map(|o| &o.0).collect();
        notches.sort_by(|a, c| a[0].x.total_cmp(&c[0].x));
        for o in notches {
            // Bottom-left, up the left side, across the head (reversed), down to bottom-right.
            ring.push(o[0]);
            ring.extend(o[2..].iter().rev());
            ring.push(o[1]);
        }
        ring.extend_from_slice(&poly[1..]);
        let holes: Vec<Vec<DVec3>> =
            outlines.iter().filter(|o| !o.2).map(|o| o.0.iter().rev().map(|c| at(*c)).collect()).collect();
        b.face_with_holes(&ring.iter().map(|c| at(*c)).collect::<Vec<_>>(), &holes, "empty_wall");
        self.note("lod3_openings");
        if l3.parts.is_some() {
            self.note("window_parts");
        }
        let back = -normal;
        let place = |c: DVec2| at(c) + back * l3.depth;
        for (o, role, _) in &outlines {
            let centre = o.iter().copied().sum::<DVec2>() / o.len() as f64;
            match l3.gap {
                Some(gap) => {
                    // Floating: the outline shrunk by the gap towards its centre, no reveals.
                    let shrunk: Vec<DVec2> = o
                        .iter()
                        .map(|c| {
                            let d = centre - *c;
                            *c + DVec2::new(gap * d.x.signum(), gap * d.y.signum())
                        })
                        .collect();
                    super::window_parts::draw(b, rng, &shrunk, &place, role, l3.parts);
                }
                None => {
                    super::window_parts::draw(b, rng, o, &place, role, l3.parts);
                    if l3.depth > 0.0 {
                        let c3 = at(centre) + back * (l3.depth / 2.0);
                        for k in 0..o.len() {
                            let (p, q) = (at(o[k]), at(o[(k + 1) % o.len()]));
                            let mut quad = vec![p, q, q + back * l3.depth, p + back * l3.depth];
                            // The reveal faces into the opening.
                            let n = crate::geom::ring_area_vector2(&quad);
                            if n.dot(c3 - (p + q) / 2.0) < 0.0 {
                                quad.reverse();
                            }
                            // Every reveal is wall, its sides, sill and soffit, and the slivers
                            // of a round head or a round window, at whatever slope: CityGML and
                            // CityJSON file them as WallSurface, and a sill is no walkable slab.
                            b.face(&quad, "empty_wall");
                        }
                    }
                }
            }
        }
    }

    /// A canopy: a flat-roof slab 0.5–2.1 m deep standing out from a wall along `a`–`c`.
    fn canopy(&self, b: &mut Builder, rng: &mut ChaCha8Rng, a: DVec3, c: DVec3, normal: DVec3) {
        let out = normal * rng.random_range(0.5..2.1);
        b.face(&[a, a + out, c + out, c], "flat_roof");
        self.note("canopies");
    }
}

/// The plan split into hole-free pieces: the ring itself, or a courtyard ring as four strips.
/// Twice the signed area of a plan ring (positive when counter-clockwise).
fn signed_area(ring: &[DVec2]) -> f64 {
    (0..ring.len()).map(|k| ring[k].perp_dot(ring[(k + 1) % ring.len()])).sum()
}

fn plan_pieces(ring: &[DVec2], court: Option<&[DVec2]>) -> Vec<Vec<DVec2>> {
    let Some(inner) = court else {
        return vec![ring.to_vec()];
    };
    // Both are axis-aligned rectangles centred on the origin (see `draw`).
    let (ox, oy) = (ring[1].x, ring[2].y);
    let (ix, iy) = (inner.iter().map(|p| p.x).fold(0.0, f64::max), inner.iter().map(|p| p.y).fold(0.0, f64::max));
    vec![
        pts(&[(-ox, -oy), (ox, -oy), (ox, -iy), (-ox, -iy)]),
        pts(&[(-ox, iy), (ox, iy), (ox, oy), (-ox, oy)]),
        pts(&[(-ox, -iy), (-ix, -iy), (-ix, iy), (-ox, iy)]),
        pts(&[(ix, -iy), (ox, -iy), (ox, iy), (ix, iy)]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    struct Stats {
        faces: BTreeMap<&'static str, usize>,
        edges: BTreeMap<&'static str, usize>,
        /// Downward-facing floor faces (the ground) and their corner counts.
        ground: Vec<usize>,
        ground_vertices: usize,
        sloped_normals: Vec<DVec3>,
        wall_vertex_counts: Vec<usize>,
        triangles: usize,
        up_floors: usize,
        /// Corner counts of the sloped-roof faces.
        sloped_corners: Vec<usize>,
        /// Farthest plan distance from the plan centre of a roof vertex and of a wall vertex.
        roof_reach: f64,
        wall_reach: f64,
        /// Roof faces whose normal does not point up (there must be none).
        down_roofs: usize,
        /// Flat roofs whose every vertex is more than 1 m below the top.
        low_flat_roofs: usize,
        /// Window faces of at least 8 corners (round windows), and wall faces facing up at
        /// 10–80° (the reveals of their lower halves).
        round_windows: usize,
        up_wall_reveals: usize,
    }

    fn stats(s: &LabelledShell) -> Stats {
        let mut st = Stats {
            faces: BTreeMap::new(),
            edges: BTreeMap::new(),
            ground: vec![],
            ground_vertices: 0,
            sloped_normals: vec![],
            wall_vertex_counts: vec![],
            triangles: 0,
            up_floors: 0,
            sloped_corners: vec![],
            roof_reach: 0.0,
            wall_reach: 0.0,
            down_roofs: 0,
            low_flat_roofs: 0,
            round_windows: 0,
            up_wall_reveals: 0,
        };
        let (lo, hi) = crate::shell::bounds(s.points.iter().copied());
        let centre = ((lo + hi) / 2.0).truncate();
        for (ring, role) in s.faces.iter().zip(&s.labels.faces) {
            *st.faces.entry(role).or_default() += 1;
            let pts: Vec<DVec3> = ring.iter().map(|&i| s.points[i as usize]).collect();
            let n = crate::geom::ring_area_vector2(&pts).normalize();
            st.triangles += usize::from(ring.len() == 3);
            // Corners: vertices where the ring turns (T-junction vertices lie on straight runs).
            let corners = (0..pts.len())
                .filter(|&k| {
                    let (a, b, c) = (pts[(k + pts.len() - 1) % pts.len()], pts[k], pts[(k + 1) % pts.len()]);
                    (b - a).normalize().cross((c - b).normalize()).length() > 0.05
                })
                .count();
            match *role {
                // The ground (a door's soffit in a LoD3 reveal faces down too, above it).
                "floor" if n.z < -0.99 && pts.iter().all(|p| p.z < lo.z + 0.01) => {
                    st.ground.push(corners);
                    st.ground_vertices = st.ground_vertices.max(ring.len());
                }
                "floor" if n.z > 0.99 => st.up_floors += 1,
                "flat_roof" if pts.iter().all(|p| p.z < hi.z - 1.0) => st.low_flat_roofs += 1,
                "sloped_roof" => {
                    st.sloped_normals.push(n);
                    st.sloped_corners.push(corners);
                }
                "empty_wall" if n.z.abs() < 1e-2 => st.wall_vertex_counts.push(corners),
                "empty_wall" if (80f64.to_radians().cos()..10f64.to_radians().cos()).contains(&n.z) => {
                    st.up_wall_reveals += 1
                }
                "window" if corners >= 8 => st.round_windows += 1,
                _ => {}
            }
            if role.ends_with("roof") {
                st.down_roofs += usize::from(n.z <= 0.0);
            }
            let reach = pts.iter().map(|p| (p.truncate() - centre).length()).fold(0.0, f64::max);
            if role.ends_with("roof") {
                st.roof_reach = st.roof_reach.max(reach);
            } else if matches!(*role, "empty_wall" | "window" | "opening") && n.z.abs() < 1e-2 {
                st.wall_reach = st.wall_reach.max(reach);
            }
        }
        for e in &s.labels.edges {
            *st.edges.entry(e.role).or_default() += 1;
        }
        st
    }

    fn has(m: &BTreeMap<&'static str, usize>, k: &str) -> bool {
        m.get(k).copied().unwrap_or(0) > 0
    }

    /// Every footprint, roof, facade and extra occurs within a few thousand buildings, and each
    /// looks like what it says.
    #[test]
    fn each_kind_has_its_geometry() {
        let mut seen: BTreeMap<&'static str, usize> = BTreeMap::new();
        for i in 0..4000 {
            let (s, t) = generate(21, i);
            let st = stats(&s);
            let mut kinds = vec![t.footprint, t.roof, t.facade];
            kinds.extend(t.extras.iter().copied());
            for k in &kinds {
                *seen.entry(k).or_default() += 1;
            }
            assert_eq!(st.down_roofs, 0, "b{i}: every roof faces up");
            let (lo, hi) = crate::shell::bounds(s.points.iter().copied());
            let rise = hi.z - lo.z - t.storeys as f64 * t.storey_height - t.knee_wall_m;
            assert!(t.roof.starts_with("flat") || rise <= 12.6, "b{i}: a {} roof rising {rise} m", t.roof);
            let no_ground = t.extras.contains(&"no_ground");
            assert_eq!(no_ground, st.ground.is_empty(), "b{i}: a ground unless drawn without");
            if t.extras.contains(&"eaves") {
                assert!(
                    st.roof_reach > st.wall_reach + 0.1,
                    "b{i}: eaves stand out {} {}",
                    st.roof_reach,
                    st.wall_reach
                );
            }
            if t.footprint == "part" {
                assert!(st.wall_reach < 4.0 && t.storeys == 1, "b{i}: a small part");
            }
            if t.extras.contains(&"terrace") {
                let plan = (hi - lo).truncate().length();
                assert!(plan >= 60.0, "b{i}: a terrace {plan} m across");
            }
            if t.extras.contains(&"lod3_openings") && !t.extras.contains(&"triangulated") {
                // Windows in holes of their wall (a wall whose only openings are ground-floor
                // doors has notches instead).
                assert!(s.has_holes() || s.labels.faces.contains(&"opening"), "b{i}: LoD3 openings");
            }
            if t.extras.contains(&"oculi") && !t.extras.contains(&"triangulated") {
                assert!(st.round_windows > 0, "b{i}: round windows");
            }
            if t.extras.contains(&"triangulated") {
                assert!(st.triangles * 10 >= s.faces.len() * 9, "b{i}: triangulated shells are (almost) all triangles");
                continue;
            }
            let ground_max = st.ground.iter().copied().max().unwrap_or(0);
            match t.footprint {
                _ if no_ground => {}
                "rect" if t.extras.contains(&"projection") => {
                    assert_eq!(st.ground, vec![8], "b{i} rect with a projection")
                }
                "rect" | "part" => assert_eq!(st.ground, vec![4], "b{i} rect"),
                "L" => assert_eq!(st.ground, vec![6], "b{i} L"),
                "T" | "U" => assert_eq!(st.ground, vec![8], "b{i} {}", t.footprint),
                "courtyard" => assert_eq!(st.ground, vec![4, 4, 4, 4], "b{i}: a courtyard's ground is four strips"),
                "orthogonal" => assert!((4..=12).contains(&ground_max), "b{i} orthogonal"),
                "polygon" => assert!((5..=8).contains(&ground_max), "b{i} polygon"),
                "round" => assert!(ground_max >= 16, "b{i} round"),
                "curved" => assert!(st.ground_vertices >= 11 && ground_max >= 4, "b{i} curved"),
                other => panic!("unknown footprint {other}"),
            }
            match t.roof {
                "flat" | "flat_parapet" | "flat_terrace" => {
                    assert!(st.sloped_normals.is_empty() && has(&st.faces, "flat_roof"), "b{i} {}", t.roof);
                    if t.roof != "flat" {
                        assert!(has(&st.edges, "railing"), "b{i}: {} has railings", t.roof);
                    }
                }
                "shed" => {
                    let n0 = st.sloped_normals[0];
                    assert!(st.sloped_normals.iter().all(|n| n.dot(n0) > 0.99), "b{i}: a shed is one plane");
                    assert!(n0.z > 30f64.to_radians().cos() - 1e-3, "b{i}: sheds are low");
                }
                "gable" => {
                    assert!(st.wall_vertex_counts.iter().any(|&c| c >= 5) || t.facade != "coarse", "b{i}: gable ends");
                    let dirs: Vec<DVec3> = st.sloped_normals.to_vec();
                    let h0 = dirs[0].truncate();
                    assert!(dirs.iter().any(|n| n.truncate().dot(h0) < 0.0), "b{i}: two opposite slopes");
                }
                "hip" => assert!(st.sloped_normals.len() >= 4, "b{i}: four hips"),
                "mansard" => {
                    let steep = st.sloped_normals.iter().filter(|n| n.z < 60f64.to_radians().cos() + 1e-3).count();
                    assert!(steep >= 4, "b{i}: steep mansard slopes {:?}", st.sloped_normals);
                    assert!(has(&st.faces, "flat_roof"), "b{i}: flat mansard top");
                }
                "vault" => {
                    assert!(st.sloped_normals.len() >= 4, "b{i}: vault segments");
                    assert!(
                        st.sloped_normals.iter().any(|n| n.z < 30f64.to_radians().cos()),
                        "b{i}: the vault's ends are steep"
                    );
                    assert!(
                        t.facade != "coarse" || st.wall_vertex_counts.iter().any(|&c| c >= 8),
                        "b{i}: arched end walls {:?} {:?}",
                        st.wall_vertex_counts,
                        t
                    );
                }
                "pyramid" => {
                    assert!(
                        st.sloped_corners.len() >= 4 && st.sloped_corners.iter().all(|&c| c == 3),
                        "b{i}: pyramid triangles {:?}",
                        st.sloped_corners
                    );
                    assert!(
                        st.sloped_normals.iter().all(|n| n.z > 60f64.to_radians().cos() - 1e-3),
                        "b{i}: at most 60°"
                    );
                }
                other => panic!("unknown roof {other}"),
            }
            match t.facade {
                "arcade" => assert!(
                    has(&st.edges, "pillar") && has(&st.edges, "beam") && has(&st.faces, "opening"),
                    "b{i} arcade {:?} {:?} {:?}",
                    st.edges,
                    st.faces,
                    t
                ),
                "half_timbered" if t.storeys >= 2 => assert!(
                    has(&st.edges, "diagonal_brace") && has(&st.edges, "beam"),
                    "b{i} timber {:?} {:?}",
                    st.edges,
                    t
                ),
                "shop" => assert!(has(&st.faces, "window"), "b{i} shop {:?} {:?}", st.faces, t),
                "coarse" | "strips" if !t.extras.contains(&"roof_windows") && !t.extras.contains(&"dormers") => {
                    assert!(!has(&st.faces, "window"), "b{i}: coarse walls have no windows")
                }
                _ => {}
            }
            if t.extras.contains(&"balconies") {
                assert!(st.up_floors > 0 && has(&st.edges, "railing"), "b{i}: balconies");
            }
            if t.extras.contains(&"porch") {
                assert_eq!(s.wires.len(), 2, "b{i}: two porch posts {:?} {:?}", s.wires, t);
                assert!(has(&st.edges, "pillar"));
            }
            if t.extras.contains(&"pipes") {
                assert!(has(&st.edges, "pipe"), "b{i}: downpipes");
            }
            if t.extras.contains(&"dormers") {
                assert!(
                    has(&st.faces, "window") && has(&st.faces, "flat_roof"),
                    "b{i}: dormers have windows and roofs"
                );
            }
            if t.extras.contains(&"setback") {
                let roofs = st.faces["flat_roof"];
                assert!(roofs > 4, "b{i}: a terrace ring plus the upper roof");
            }
            if t.extras.contains(&"fragments") {
                let n = &st.sloped_normals;
                assert!(
                    (0..n.len()).any(|a| (a + 1..n.len()).any(|b| n[a].dot(n[b]) > 0.9999)),
                    "b{i}: a roof plane in coplanar pieces"
                );
            }
            if t.extras.contains(&"canopies") {
                assert!(st.low_flat_roofs >= 1, "b{i}: a canopy below the top");
            }
            if t.extras.contains(&"ledges") {
                let canopies = t.extras.contains(&"canopies");
                assert!(
                    canopies || (2..=5).contains(&st.faces["flat_roof"]),
                    "b{i}: one to four ledges and the upper roof {:?}",
                    st.faces
                );
                assert!(st.low_flat_roofs >= 1, "b{i}: a ledge below the top");
            }
            if FOOTPRINTS.iter().chain(&ROOFS).chain(&FACADES).chain(&EXTRAS).all(|k| seen.contains_key(k)) {
                break;
            }
        }
        for k in FOOTPRINTS.iter().chain(&ROOFS).chain(&FACADES).chain(&EXTRAS) {
            assert!(seen.contains_key(k), "{k} never drawn: {seen:?}");
        }
    }

    /// Round windows recessed in their wall have reveals all round: the lower half's face up
    /// and are wall, as a real LoD3 file files them (FZK-Haus's round gable window).
    #[test]
    fn round_windows_have_upward_wall_reveals() {
        let found = (0..4000).map(|i| generate(22, i)).find(|(s, t)| {
            t.extras.contains(&"oculi") && !t.extras.contains(&"triangulated") && stats(s).up_wall_reveals >= 4
        });
        let (s, _) = found.expect("a recessed round window within 4000 buildings");
        let st = stats(&s);
        assert!(st.round_windows > 0 && st.down_roofs == 0, "{} round windows", st.round_windows);
    }

    /// A knee wall's short band under the eaves holds small windows on a low sill: some window
    /// stands 0.1–0.35 m above the top storey line, shorter than the storeys' windows.
    #[test]
    fn knee_walls_have_small_windows_in_their_short_band() {
        let mut checked = 0;
        for i in 0..600 {
            let (s, t) = generate(23, i);
            // Pitched roofs have level eaves; a shed's walls, or a flat roof's as it drains, rise
            // with the roof, so their top band may be a storey's height.
            let level_eaves = matches!(t.roof, "gable" | "hip" | "mansard" | "pyramid");
            if t.knee_wall_m == 0.0 || t.facade != "windows" || !level_eaves || t.extras.contains(&"lod3_openings") {
                continue;
            }
            let (lo, _) = crate::shell::bounds(s.points.iter().copied());
            let top_storey = lo.z + t.storeys as f64 * t.storey_height;
            let in_band = s.faces.iter().zip(&s.labels.faces).filter(|(r, role)| {
                let zs: Vec<f64> = r.iter().map(|&k| s.points[k as usize].z).collect();
                let (z0, z1) = zs.iter().fold((f64::MAX, f64::MIN), |(a, b), z| (a.min(*z), b.max(*z)));
                **role == "window"
                    && (top_storey + 0.1..top_storey + 0.35).contains(&z0)
                    && z1 - z0 < 0.7 * t.storey_height
            });
            assert!(in_band.count() > 0, "b{i}: a {} m knee wall without a window in it: {t:?}", t.knee_wall_m);
            checked += 1;
        }
        assert!(checked >= 10, "only {checked} knee walls with windows in 600 buildings");
    }

    /// Plan corners of the ground (turning points of its ring, seen from above) with whether
    /// each is an inner (reflex) corner, and the plan positions of the vertical pipe edges.
    fn corners_and_pipes(s: &LabelledShell) -> (Vec<(DVec2, bool)>, Vec<DVec2>) {
        let ground = s.faces.iter().zip(&s.labels.faces).find(|(r, role)| {
            let pts: Vec<DVec3> = r.iter().map(|&i| s.points[i as usize]).collect();
            **role == "floor" && crate::geom::ring_area_vector2(&pts).z < 0.0
        });
        let Some((ring, _)) = ground else {
            return (vec![], vec![]);
        };
        // The ground faces down: reversed, its ring runs counter-clockwise from above.
        let plan: Vec<DVec2> = ring.iter().rev().map(|&i| s.points[i as usize].truncate()).collect();
        let n = plan.len();
        let corners = (0..n)
            .filter_map(|k| {
                let (p, c, q) = (plan[(k + n - 1) % n], plan[k], plan[(k + 1) % n]);
                let turn = (c - p).normalize().perp_dot((q - c).normalize());
                (turn.abs() > 0.5).then_some((c, turn < 0.0))
            })
            .collect();
        let pipes = s
            .labels
            .edges
            .iter()
            .filter(|e| e.role == "pipe")
            .map(|e| (s.points[e.v[0] as usize], s.points[e.v[1] as usize]))
            .filter(|(a, b)| (a.truncate() - b.truncate()).length() < 0.01)
            .map(|(a, _)| a.truncate())
            .collect();
        (corners, pipes)
    }

    /// Downpipes run along the walls in inner corners (L, T, U plans, notches, a stepped-out
    /// front, a courtyard's corners) and down outer corners, but not down the short sides of a
    /// shallow projection.
    #[test]
    fn downpipes_in_inner_corners_and_along_stepped_fronts() {
        let (mut inner_seen, mut projection_seen, mut court_seen) = (0, 0, 0);
        for i in 0..3000 {
            let (s, t) = generate(33, i);
            // Gaps may take both walls of a corner, and its pipe edge with them.
            if !t.extras.contains(&"pipes")
                || ["no_ground", "triangulated", "gaps"].iter().any(|x| t.extras.contains(x))
            {
                continue;
            }
            let (corners, pipes) = corners_and_pipes(&s);
            let piped = |c: DVec2| pipes.iter().any(|p| p.distance(c) < 0.01);
            if matches!(t.footprint, "L" | "T" | "U") {
                assert!(corners.iter().any(|(_, inner)| *inner), "b{i}: {} plans have inner corners", t.footprint);
                for (c, inner) in &corners {
                    assert!(
                        piped(*c),
                        "b{i}: a pipe down the {} corner at {c} {t:?} {corners:?}",
                        if *inner { "inner" } else { "outer" }
                    );
                }
                inner_seen += 1;
            }
            if t.footprint == "courtyard" {
                // Four outer corners and the yard's four (inner) corners.
                let mut spots: Vec<DVec2> = Vec::new();
                for p in &pipes {
                    if spots.iter().all(|q| q.distance(*p) > 0.01) {
                        spots.push(*p);
                    }
                }
                assert_eq!(spots.len(), 8, "b{i}: courtyard pipes at {spots:?}");
                court_seen += 1;
            }
            if t.extras.contains(&"projection") {
                assert_eq!(corners.len(), 8, "b{i}");
                let inner: Vec<DVec2> = corners.iter().filter(|c| c.1).map(|c| c.0).collect();
                assert_eq!(inner.len(), 2, "b{i}: a projection meets the front in two inner corners");
                assert!(inner.iter().all(|c| piped(*c)), "b{i}: pipes along the front where it steps out");
                // The projection's own outer corners sit on sides shorter than 1.2 m: no pipe.
                let shallow = corners.iter().filter(|(c, inner)| !inner && !piped(*c)).count();
                let depth = inner
                    .iter()
                    .map(|c| corners.iter().filter(|o| !o.1).map(|o| o.0.distance(*c)).fold(f64::INFINITY, f64::min))
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(shallow, if depth < 1.2 { 2 } else { 0 }, "b{i}: depth {depth}");
                projection_seen += 1;
            }
            if inner_seen >= 10 && projection_seen >= 5 && court_seen >= 5 {
                return;
            }
        }
        panic!("too few plans drawn: {inner_seen} L/T/U, {projection_seen} projections, {court_seen} courtyards");
    }

    #[test]
    fn buildings_are_independent_of_each_other_and_deterministic() {
        let (a, ta) = generate(3, 17);
        let (b, tb) = generate(3, 17);
        assert_eq!(a.obj_text(), b.obj_text());
        assert_eq!(ta, tb);
        let (c, _) = generate(4, 17);
        assert_ne!(a.obj_text(), c.obj_text());
    }
}

//! The surfaces' trim at `detail high`, after every slot is placed: ridge and hip caps along the
//! convex edges where two sloped roofs meet, gutters along a sloped roof's eaves, verge boards
//! under its sloping edges over a gable where the roof's θ asks, a plinth
//! along the foot of every wall that stands on the ground, a cornice under the crown of a
//! wall that meets a flat roof or stands free (a parapet), and where the wall's θ asks, a string
//! course along its storey lines and quoins up its outer corners. Each is cut into pieces of at most
//! 1.5 m, and each piece is placed under the same hard constraints as a component (tested against
//! the shell but its own faces and against every component placed, then occupying the world), so
//! a gutter stops short of a downpipe and a plinth of a door rather than collide. They belong to
//! no slot: one component per surface (`face_012_sloped_roof_trim`), rebuilt with every build.

use std::collections::{BTreeMap, BTreeSet};

use glam::{DVec3, Quat, Vec3};

use super::placement::Ctx;
use super::world::World;
use super::{Building, Component, Instance};
use crate::library::mesh::Mesh;
use crate::params::ParamValue;
use crate::recipe::SlotKind;

/// The longest piece of a ridge, gutter or plinth (m).
const PIECE_M: f64 = 1.5;
/// The most pieces one run of trim is cut into (a 10 km block's cornice is 6,700): a size from a
/// runaway shell cannot make a loop without end.
const MAX_PIECES: usize = 20_000;

/// One run of trim: a straight edge, and what to draw along it.
struct Run {
    face: usize,
    a: DVec3,
    b: DVec3,
    /// The shell edge it runs along: its faces and those at its ends are its hosts.
    edge: usize,
    kind: Kind,
}

#[derive(Clone, Copy)]
enum Kind {
    /// A cap on a ridge or hip, rolled to bisect the two roof planes (`up`).
    Cap { up: DVec3 },
    /// A half-round gutter hanging off an eave, `out` the roof's downslope direction in plan.
    Gutter { out: DVec3 },
    /// A verge (barge) board under a roof's sloping edge, in front of the gable wall (`out` its
    /// normal), in `material`.
    Verge { out: DVec3, material: &'static str },
    /// A plinth on a wall's foot, `out` the wall's normal.
    Plinth { out: DVec3 },
    /// A cornice (a coping on a parapet) under a wall's crown, `out` the wall's normal.
    Cornice { out: DVec3 },
    /// A string course along a storey line between two wall pieces, `out` the wall's normal.
    Course { out: DVec3 },
    /// Quoins up an outer corner between walls `f` (the run's face) and `g`: `out_f` and
    /// `out_g` their normals, `in_f` and `in_g` the directions into each wall from the corner.
    Quoin { out_f: DVec3, out_g: DVec3, in_f: DVec3, in_g: DVec3 },
}

/// A quoin's height and the course it repeats on (m), its long and short lengths, how far it
/// stands proud.
const QUOIN_M: f64 = 0.26;
const QUOIN_COURSE_M: f64 = 0.3;
const QUOIN_LONG_M: f64 = 0.45;
const QUOIN_SHORT_M: f64 = 0.25;
const QUOIN_PROUD_M: f64 = 0.03;

fn flag(theta: &BTreeMap<String, ParamValue>, name: &str) -> bool {
    matches!(theta.get(name), Some(ParamValue::Bool(true)))
}

/// Adds the trim of every built sloped roof and wall to `b`, testing each piece against `world`.
pub(super) fn add(ctx: &mut Ctx, world: &mut World, b: &mut Building) {
    let role_of: BTreeMap<usize, (String, String)> = b
        .components
        .iter()
        .filter(|c| c.kind == SlotKind::Face && c.boxes.is_empty() && !c.instances.is_empty())
        .map(|c| {
            let material = ctx.meshes[c.instances[0].mesh].tris.keys().next().cloned().unwrap_or_default();
            (c.slot, (c.role.clone(), material))
        })
        .collect();
    // The walls whose θ asks for quoins and string courses.
    let asks = |name: &str| -> BTreeSet<usize> {
        b.components
            .iter()
            .filter(|c| c.kind == SlotKind::Face && c.role == "empty_wall" && flag(&c.theta, name))
            .map(|c| c.slot)
            .collect()
    };
    let (quoins, courses) = (asks("quoins"), asks("string_courses"));
    // The roofs whose θ asks for verge boards, in what.
    let verges: BTreeMap<usize, &'static str> = b
        .components
        .iter()
        .filter(|c| c.kind == SlotKind::Face && c.role == "sloped_roof")
        .filter_map(|c| match c.theta.get("verge_boards") {
            Some(ParamValue::Text(t)) if t == "painted" => Some((c.slot, "timber_painted_white")),
            Some(ParamValue::Text(t)) if t == "timber" => Some((c.slot, "timber_dark")),
            _ => None,
        })
        .collect();
    let shell = ctx.shell;
    let ground = ctx.g.bbox_min.z;
    let mut runs: Vec<Run> = Vec::new();
    for (&f, (role, _)) in &role_of {
        let n = ctx.g.faces[f].normal;
        let zs: Vec<f64> =
            shell.faces[f].rings.first().into_iter().flatten().map(|&v| shell.vertices[v as usize].z).collect();
        let zmin = zs.iter().copied().fold(f64::INFINITY, f64::min);
        let zmax = zs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for &e in &shell.faces[f].edges {
            let edge = &shell.edges[e as usize];
            let (a, bb) = (shell.vertices[edge.v[0] as usize], shell.vertices[edge.v[1] as usize]);
            let len = (bb - a).length();
            if len < 0.3 {
                continue;
            }
            // Level within 3° (real eaves lean a little, and the wall's foot follows the terrain).
            let level = (bb.z - a.z).abs() < 0.05 * len;
            let others: Vec<usize> = edge.faces.iter().map(|&g| g as usize).filter(|&g| g != f).collect();
            let edge_id = e as usize;
            match role.as_str() {
                "sloped_roof" => {
                    // A ridge or hip: another sloped roof on the edge, both falling away from it;
                    // drawn once, by the face with the smaller id.
                    if let [g] = others[..]
                        && g > f
                        && role_of.get(&g).is_some_and(|(r, _)| r == "sloped_roof")
                    {
                        let m = (a + bb) * 0.5;
                        let below = |h: usize| {
                            ctx.g.faces[h].centre.z < m.z - 0.05 && (ctx.g.faces[h].centre - m).dot(n) < 0.05
                        };
                        let up = (n + ctx.g.faces[g].normal).normalize_or_zero();
                        if below(f) && below(g) && up.z > 0.3 {
                            runs.push(Run { face: f, a, b: bb, edge: edge_id, kind: Kind::Cap { up } });
                        }
                        continue;
                    }
                    // An eave: a level edge along the roof's foot (in the lowest tenth of its
                    // rise), with a wall (or nothing) under it.
                    let plan = DVec3::new(n.x, n.y, 0.0);
                    let eave = level
                        && (a.z + bb.z) * 0.5 - zmin <= 0.1 * (zmax - zmin) + 0.02
                        && plan.length() > 0.2
                        && others.iter().all(|g| role_of.get(g).is_none_or(|(r, _)| r != "sloped_roof"));
                    if eave {
                        runs.push(Run {
                            face: f,
                            a,
                            b: bb,
                            edge: edge_id,
                            kind: Kind::Gutter { out: plan.normalize() },
                        });
                        continue;
                    }
                    // A verge: a sloping edge (between 10° and 70°) over an upright wall, the
                    // gable under the roof's side.
                    let rise = (bb.z - a.z).abs() / len;
                    if let Some(&material) = verges.get(&f)
                        && (0.17..0.94).contains(&rise)
                        && let Some(&g) = others.iter().find(|&&g| {
                            role_of.get(&g).is_some_and(|(r, _)| r == "empty_wall")
                                && ctx.g.faces[g].normal.z.abs() < 0.2
                        })
                    {
                        let ng = ctx.g.faces[g].normal;
                        let out = DVec3::new(ng.x, ng.y, 0.0).normalize_or_zero();
                        runs.push(Run { face: f, a, b: bb, edge: edge_id, kind: Kind::Verge { out, material } });
                    }
                }
                // A wall's foot: its lowest edge, near the ground, with the ground (or nothing)
                // under it rather than another wall piece.
                "empty_wall"
                    if level
                        && n.z.abs() < 0.2
                        && (a.z + bb.z) * 0.5 - zmin < 0.05
                        && (a.z + bb.z) * 0.5 - ground < 1.0
                        && others.iter().all(|g| role_of.get(g).is_none_or(|(r, _)| r == "floor")) =>
                {
                    let out = DVec3::new(n.x, n.y, 0.0).normalize_or_zero();
                    runs.push(Run { face: f, a, b: bb, edge: edge_id, kind: Kind::Plinth { out } });
                }
                // A wall's crown: its highest edge, under a flat roof or free (a parapet), not
                // under another wall piece or a sloped roof's eave (that has its gutter).
                "empty_wall"
                    if level
                        && n.z.abs() < 0.2
                        && zmax - (a.z + bb.z) * 0.5 < 0.05
                        && zmax - zmin > 1.0
                        && others.iter().all(|g| role_of.get(g).is_none_or(|(r, _)| r == "flat_roof")) =>
                {
                    let out = DVec3::new(n.x, n.y, 0.0).normalize_or_zero();
                    runs.push(Run { face: f, a, b: bb, edge: edge_id, kind: Kind::Cornice { out } });
                }
                // A storey line: the wall piece's top edge, a coplanar wall piece over it, well
                // above the ground; drawn by the piece below.
                "empty_wall"
                    if courses.contains(&f)
                        && level
                        && n.z.abs() < 0.2
                        && zmax - (a.z + bb.z) * 0.5 < 0.05
                        && (a.z + bb.z) * 0.5 - ground > 1.5
                        && matches!(others[..], [g] if role_of.get(&g).is_some_and(|(r, _)| r == "empty_wall")
                            && ctx.g.faces[g].normal.dot(n) > 0.99
                            && ctx.g.faces[g].centre.z > (a.z + bb.z) * 0.5) =>
                {
                    let out = DVec3::new(n.x, n.y, 0.0).normalize_or_zero();
                    runs.push(Run { face: f, a, b: bb, edge: edge_id, kind: Kind::Course { out } });
                }
                // An outer corner between two walls (convex, at least 60° between them), upright:
                // quoins, drawn by the wall with the smaller id.
                "empty_wall"
                    if quoins.contains(&f)
                        && (bb.z - a.z).abs() > 0.9 * len
                        && ctx.g.edges[edge_id].convex == Some(true)
                        && matches!(others[..], [g] if g > f && role_of.get(&g).is_some_and(|(r, _)| r == "empty_wall")
                            && ctx.g.faces[g].normal.dot(n) < 0.5) =>
                {
                    let g = others[0];
                    let ng = ctx.g.faces[g].normal;
                    let into = |c: DVec3, out: DVec3| {
                        let d = (bb - a).normalize_or_zero();
                        let v = c - a;
                        (v - d * v.dot(d) - out * v.dot(out)).normalize_or_zero()
                    };
                    let kind = Kind::Quoin {
                        out_f: n,
                        out_g: ng,
                        in_f: into(ctx.g.faces[f].centre, n),
                        in_g: into(ctx.g.faces[g].centre, ng),
                    };
                    let (lo, hi) = if a.z <= bb.z { (a, bb) } else { (bb, a) };
                    runs.push(Run { face: f, a: lo, b: hi, edge: edge_id, kind });
                }
                _ => {}
            }
        }
    }
    let mut by_face: BTreeMap<usize, Vec<Run>> = BTreeMap::new();
    for run in runs {
        by_face.entry(run.face).or_default().push(run);
    }
    for (f, runs) in by_face {
        let (role, surface) = role_of.get(&f).cloned().unwrap_or_default();
        // The pieces occupy the world under the index the component will have.
        let idx = b.components.len();
        let (mut instances, mut boxes, mut hosts) = (Vec::new(), Vec::new(), BTreeSet::from([f]));
        for run in runs {
            let material = match run.kind {
                Kind::Cap { .. } => surface.as_str(),
                Kind::Gutter { .. } => "zinc",
                Kind::Verge { material, .. } => material,
                Kind::Plinth { .. } | Kind::Cornice { .. } | Kind::Course { .. } | Kind::Quoin { .. } => "stone_ashlar",
            };
            let len = (run.b - run.a).length();
            let mut run_hosts = ctx.edge_hosts(run.edge);
            run_hosts.insert(f);
            // Pieces along the run; quoins on their courses counted from the ground, so the
            // long and short blocks alternate the same way on every piece of a corner.
            let meshes: Vec<Mesh> = match run.kind {
                Kind::Quoin { .. } => {
                    let first = ((run.a.z - ground) / QUOIN_COURSE_M).ceil().max(0.0) as i64;
                    (first..)
                        .map(|k| (k, ground + k as f64 * QUOIN_COURSE_M))
                        .take_while(|(_, z)| z + QUOIN_M <= run.b.z + 1e-6)
                        .map(|(k, z)| {
                            let at = run.a + (run.b - run.a) * ((z - run.a.z) / (run.b.z - run.a.z).max(1e-9));
                            quoin(material, at, k % 2 == 0, run.kind)
                        })
                        .collect()
                }
                _ => {
                    let pieces = crate::num::count((len / PIECE_M).ceil(), MAX_PIECES).max(1);
                    (0..pieces)
                        .map(|k| {
                            let p = run.a + (run.b - run.a) * (k as f64 / pieces as f64);
                            let q = run.a + (run.b - run.a) * ((k + 1) as f64 / pieces as f64);
                            piece(material, p, q, run.kind)
                        })
                        .collect()
                }
            };
            for m in meshes {
                if m.boxes.is_empty() || (ctx.cx.opts.constraints && !world.hits(&m.boxes, &run_hosts, None).is_empty())
                {
                    continue;
                }
                if ctx.cx.opts.constraints {
                    world.occupy(&m.boxes, idx);
                }
                boxes.extend(m.boxes.iter().copied());
                instances.push(Instance { mesh: ctx.store(None, m), rot: Quat::IDENTITY, t: Vec3::ZERO });
            }
            hosts.extend(run_hosts);
        }
        if instances.is_empty() {
            continue;
        }
        b.components.push(Component::unslotted(
            format!("face_{f:03}_{role}_trim"),
            f,
            &role,
            instances,
            boxes.into(),
            hosts,
        ));
    }
}

/// The mesh of one piece from `p` to `q` (building frame).
fn piece(material: &str, p: DVec3, q: DVec3, kind: Kind) -> Mesh {
    let mut m = Mesh::default();
    let d = (q - p).normalize_or_zero();
    let len = (q - p).length() as f32;
    let (c, up) = match kind {
        Kind::Cap { up } => ((p + q) * 0.5 + up * 0.03, up),
        Kind::Verge { out, .. } => {
            // Hanging under the edge, square to its slope, in the wall's plane just proud of it.
            let square = (DVec3::Z - d * d.z).normalize_or_zero();
            ((p + q) * 0.5 + out * 0.022 - square * 0.11, DVec3::Z)
        }
        Kind::Gutter { out } => ((p + q) * 0.5 + out * 0.1 - DVec3::Z * 0.07, DVec3::Z),
        Kind::Plinth { out } => ((p + q) * 0.5 + out * 0.025 + DVec3::Z * 0.25, DVec3::Z),
        Kind::Cornice { out } => ((p + q) * 0.5 + out * 0.04 - DVec3::Z * 0.045, DVec3::Z),
        Kind::Course { out } => ((p + q) * 0.5 + out * 0.03, DVec3::Z),
        Kind::Quoin { .. } => return m,
    };
    // A right-handed frame: x along the run, y up (as asked, made square to the run), z aside.
    let side = d.cross(up).normalize_or_zero();
    let up = side.cross(d);
    let rot = Quat::from_mat3(&glam::Mat3::from_cols(d.as_vec3(), up.as_vec3(), side.as_vec3())).normalize();
    let half = match kind {
        Kind::Cap { .. } => Vec3::new(len / 2.0, 0.05, 0.1),
        Kind::Gutter { .. } => Vec3::new(len / 2.0, 0.045, 0.06),
        Kind::Verge { .. } => Vec3::new(len / 2.0, 0.11, 0.018),
        Kind::Plinth { .. } => Vec3::new(len / 2.0, 0.25, 0.025),
        Kind::Cornice { .. } => Vec3::new(len / 2.0, 0.04, 0.04),
        Kind::Course { .. } => Vec3::new(len / 2.0, 0.075, 0.03),
        Kind::Quoin { .. } => Vec3::ZERO,
    };
    match kind {
        Kind::Gutter { .. } => {
            let axis = d.as_vec3() * (len / 2.0);
            m.cylinder(material, c.as_vec3() - axis, c.as_vec3() + axis, 0.06, 10);
        }
        _ => m.cuboid(material, c.as_vec3(), half, rot),
    }
    m
}

/// One quoin at the corner point `at` (its foot): a block on each wall, the long one on the run's
/// wall when `long_on_f`, each reaching past the corner by the other's proud so they close it.
fn quoin(material: &str, at: DVec3, long_on_f: bool, kind: Kind) -> Mesh {
    let mut m = Mesh::default();
    let Kind::Quoin { out_f, out_g, in_f, in_g } = kind else { return m };
    let (lf, lg) = if long_on_f { (QUOIN_LONG_M, QUOIN_SHORT_M) } else { (QUOIN_SHORT_M, QUOIN_LONG_M) };
    for (out, inward, l) in [(out_f, in_f, lf), (out_g, in_g, lg)] {
        if inward == DVec3::ZERO || out == DVec3::ZERO {
            continue;
        }
        // From the corner (less the other block's proud) to `l` into the wall, proud of it.
        let from = -QUOIN_PROUD_M;
        let c = at + inward * ((from + l) / 2.0) + out * (QUOIN_PROUD_M / 2.0) + DVec3::Z * (QUOIN_M / 2.0);
        let side = out.cross(inward).normalize_or_zero();
        let rot = Quat::from_mat3(&glam::Mat3::from_cols(inward.as_vec3(), side.as_vec3(), out.as_vec3())).normalize();
        let half = Vec3::new(((l - from) / 2.0) as f32, (QUOIN_M / 2.0) as f32, (QUOIN_PROUD_M / 2.0) as f32);
        m.cuboid(material, c.as_vec3(), half, rot);
    }
    m
}

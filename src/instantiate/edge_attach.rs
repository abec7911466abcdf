//! EdgeAttach / Sweep (appendix C): serves `beam`, `diagonal_brace` and `pipe` edges — a section
//! swept along the edge, its back set against the surface the edge lies on. Constraints: at each
//! joint it is trimmed clear of the members placed before it (pillars, then beams, then braces
//! and pipes), and its boxes collide with nothing but the faces at the edge and its ends; a
//! fallback asset is also tried at 60% of its section.

use std::collections::BTreeMap;

use glam::{DVec3, Quat, Vec3};

use super::Component;
use super::placement::{Candidate, Ctx, Failure, commit, frame, key, slimmer_thetas, v3};
use super::world::World;
use crate::attrs::SlotAttributes;
use crate::library::mesh::{self, number};
use crate::library::{Asset, Geometry};
use crate::num::Clamp;
use crate::params::ParamValue;

/// The outward direction of an edge: the mean normal of its wall-like faces (of all its faces
/// when none is steep), perpendicular to the edge. A beam where a wall meets a balcony slab
/// lies against the wall, not at 45° between the two.
fn outward(ctx: &Ctx, e: usize, dir: DVec3) -> DVec3 {
    let normals: Vec<DVec3> = ctx.shell.edges[e].faces.iter().map(|&f| ctx.g.faces[f as usize].normal).collect();
    let steep: Vec<DVec3> = normals.iter().copied().filter(|n| n.z.abs() < 0.5).collect();
    let n: DVec3 = if steep.is_empty() { normals.iter().sum() } else { steep.iter().sum() };
    let n = n - dir * n.dot(dir);
    if n.length() > 1e-6 {
        return n.normalize();
    }
    let h = dir.cross(DVec3::Z);
    if h.length() > 1e-6 { h.normalize() } else { DVec3::X }
}

/// EdgeAttach / Sweep: a section swept along the edge, set against its surface, trimmed where it
/// meets a member placed before it (pillars, then beams, then braces and pipes).
pub(super) fn edge_attach(
    ctx: &mut Ctx,
    world: &World,
    s: &SlotAttributes,
    asset: &Asset,
    theta: &BTreeMap<String, ParamValue>,
    fallback: bool,
) -> Result<Component, Failure> {
    let e = &ctx.shell.edges[s.id];
    let (a, b) = (ctx.shell.vertices[e.v[0] as usize], ctx.shell.vertices[e.v[1] as usize]);
    let len = a.distance(b);
    if len < 0.05 {
        return Err(Failure::DoesNotFit("the edge is too short".into()));
    }
    let dir = (b - a) / len;
    let n = outward(ctx, s.id, dir);
    let (width, depth) = section_of(&s.role, theta);
    let generator = asset.generator().to_string();
    let section = match theta.get("cross_section") {
        Some(ParamValue::Text(x)) => x.clone(),
        _ => "rectangular".into(),
    };
    let prio = |r: &str| match r {
        "pillar" => 0,
        "beam" => 1,
        _ => 2,
    };
    let my = prio(&s.role);
    // The section asked for, then (under constraints) slimmer ones (`slimmer_thetas`).
    let mut sections = vec![(width, depth, theta.clone())];
    if ctx.cx.opts.constraints {
        sections.extend(slimmer(asset, &s.role, theta, fallback));
    }
    // An upright downpipe that collides at every section (most often with a roof that
    // oversails the wall, on a real shell) is then tried stopping short of its head, as a real
    // one stops under the eave: by `SHORTER_PIPE_M` in turn, keeping at least half its length.
    let upright_pipe = s.role == "pipe" && dir.z.abs() > 0.9;
    // A downpipe that goes on up into another pipe edge (a corner the cut shell split at a storey
    // line) has no hopper at its head, only the run's top one has, and is never stopped short.
    let head_end = usize::from(dir.z > 0.0);
    let head = e.v[head_end];
    let goes_on = upright_pipe
        && ctx.edges_at.get(&head).into_iter().flatten().any(|&o| {
            let far = ctx.shell.edges[o].other_end(head);
            let up = (ctx.shell.vertices[far as usize] - ctx.shell.vertices[head as usize]).normalize_or_zero();
            o != s.id && ctx.edge_role.get(&o).is_some_and(|r| r == "pipe") && up.z > 0.9
        });
    let shorter: &[f64] = if upright_pipe && !goes_on && ctx.cx.opts.constraints { &SHORTER_PIPE_M } else { &[] };
    let tries = std::iter::once(0.0)
        .chain(shorter.iter().copied().filter(|&c| c <= len / 2.0))
        .flat_map(|cut| sections.iter().map(move |sec| (cut, sec)));
    let mut last = Failure::DoesNotFit("no section fits".into());
    for (cut, (width, depth, theta)) in tries {
        let (width, depth) = (*width, *depth);
        let half = (width.max(depth) / 2.0) as f32;
        // Trim at each end against earlier members there.
        let mut trim = [0.0f64; 2];
        if ctx.cx.opts.constraints {
            let before = |other: usize| ctx.edge_role.get(&other).is_some_and(|r| (prio(r), other) < (my, s.id));
            trim[0] = joint_trim(ctx, s.id, e.v[0], dir, f64::from(half), &before);
            trim[1] = joint_trim(ctx, s.id, e.v[1], -dir, f64::from(half), &before);
        }
        trim[head_end] += cut;
        let l = len - trim[0] - trim[1];
        if l < 0.05 {
            last = Failure::DoesNotFit(format!("trimmed at its joints it would be {:.2} m long", l));
            continue;
        }
        let back = match s.role.as_str() {
            "pipe" => 0.03,
            _ if e.faces.is_empty() => -depth / 2.0,
            _ => -0.4 * depth,
        };
        let y = n.cross(dir).normalize();
        let rot = frame(dir, y, n);
        // The world's up in the member's frame, as far as a section needs it (so equal members
        // still share one mesh): which end of an upright pipe is its head, which side of a
        // level beam its top.
        let sign = |x: f64, at: f64| if x.abs() > at { x.signum() as f32 } else { 0.0 };
        let up = Vec3::new(if goes_on { 0.0 } else { sign(dir.z, 0.9) }, sign(y.z, 0.7), 0.0);
        let t = v3(a + dir * trim[0]);
        let local = match &asset.geometry {
            Geometry::Mesh(m) => {
                let mut f = mesh::fitted(m, Vec3::new(depth as f32, l as f32, width as f32), false);
                // A user's member is modelled standing up (+y): lay it along +x.
                f = f.transformed(Quat::from_rotation_z(-std::f32::consts::FRAC_PI_2), Vec3::ZERO);
                f
            }
            _ => mesh::sweep(
                asset,
                &mesh::Section {
                    generator: &generator,
                    shape: &section,
                    width: width as f32,
                    depth: depth as f32,
                    back: back as f32,
                    up,
                },
                l as f32,
                ctx.cx.opts.detail,
            ),
        };
        let k =
            key(asset, theta, &[l as f32, width as f32, depth as f32, back as f32, up.x, up.y]) + &section + &generator;
        // A pipe stopped short says so: its θ gives the length built.
        let shortened = (cut > 0.0).then(|| {
            let mut t = theta.clone();
            t.insert("length_m".into(), ParamValue::Number(crate::geom::round6(len - cut)));
            t
        });
        match commit(
            ctx,
            world,
            s,
            shortened.as_ref().unwrap_or(theta),
            Candidate { parts: vec![(Some(k), local, t)], rot, hosts: ctx.edge_hosts(s.id) },
        ) {
            Ok(c) => return Ok(c),
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// How much shorter at its head an upright pipe that collides is tried, in turn (m).
const SHORTER_PIPE_M: [f64; 3] = [0.3, 0.6, 1.2];

/// [`slimmer_thetas`] for a swept member, each with the section it gives.
fn slimmer(
    asset: &Asset,
    role: &str,
    theta: &BTreeMap<String, ParamValue>,
    fallback: bool,
) -> Vec<(f64, f64, BTreeMap<String, ParamValue>)> {
    let names: &[&str] = match role {
        "beam" => &["width_m", "depth_m"],
        "pipe" => &["radius_m"],
        _ => &["width_m"],
    };
    slimmer_thetas(asset, names, theta, fallback)
        .into_iter()
        .map(|t| {
            let (w, d) = section_of(role, &t);
            (w, d, t)
        })
        .collect()
}

/// A swept member's section (width × depth) from θ.
fn section_of(role: &str, t: &BTreeMap<String, ParamValue>) -> (f64, f64) {
    match role {
        "beam" => (number(t, "width_m", 0.15), number(t, "depth_m", 0.2)),
        "pipe" => (2.0 * number(t, "radius_m", 0.05), 2.0 * number(t, "radius_m", 0.05)),
        _ => (number(t, "width_m", 0.15), number(t, "width_m", 0.15)),
    }
}

/// How far a member leaving vertex `v` along `out_dir` with half width `half` must start to
/// clear the members at `v` that come before it (`before`), never the edge itself.
fn joint_trim(ctx: &Ctx, me: usize, v: u32, out_dir: DVec3, half: f64, before: &dyn Fn(usize) -> bool) -> f64 {
    let here = ctx.shell.vertices[v as usize];
    let mut trim = 0.0f64;
    for &other in ctx.members_at.get(&v).into_iter().flatten() {
        if other == me || !before(other) {
            continue;
        }
        let oh = ctx.member_half[&other];
        let far = ctx.shell.edges[other].other_end(v);
        let od = (ctx.shell.vertices[far as usize] - here).normalize_or_zero();
        let cos = out_dir.dot(od).clamped(-1.0, 1.0);
        if cos < -0.98 {
            continue; // a continuation of this member, pointing away
        }
        let sin = (1.0 - cos * cos).sqrt().max(1e-3);
        trim = trim.max((f64::from(oh) + half * cos.abs()) / sin);
    }
    trim
}

/// A railing's trim against every member at its end.
pub(super) fn member_trim(ctx: &Ctx, me: usize, v: u32, out_dir: DVec3, half: f64) -> f64 {
    joint_trim(ctx, me, v, out_dir, half, &|_| true)
}

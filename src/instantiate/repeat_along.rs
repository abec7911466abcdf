//! RepeatAlong (appendix C): serves `railing` edges — units of the asset's length repeated along
//! the edge, set back onto the slab they guard, the last unit truncated. Constraints: at a corner
//! shared with another railing one post serves both (the edge with the smaller id owns it), the
//! run starts clear of the members at its ends, and its boxes collide with nothing but the
//! faces at the edge and its ends.

use std::collections::BTreeMap;

use glam::{DVec3, Vec3};

use super::Component;
use super::edge_attach::member_trim;
use super::placement::{Candidate, Ctx, Failure, commit, frame, key, v3};
use super::world::World;
use crate::attrs::SlotAttributes;
use crate::library::mesh::{self, Mesh, number};
use crate::library::{Asset, Geometry};
use crate::num::Clamp;
use crate::params::ParamValue;

/// The most units one run is made of (a 10 km railing of 1 m units is 10,000): a size from a
/// runaway shell cannot make a loop without end.
const MAX_UNITS: usize = 50_000;

/// RepeatAlong: units of the asset's length along the edge, set back onto the slab it guards; the
/// last unit truncated; at a corner shared with another railing one post serves both (the edge
/// with the smaller id owns it, the other starts clear of it).
pub(super) fn repeat_along(
    ctx: &mut Ctx,
    world: &World,
    s: &SlotAttributes,
    asset: &Asset,
    theta: &BTreeMap<String, ParamValue>,
) -> Result<Component, Failure> {
    let e = &ctx.shell.edges[s.id];
    let (a, b) = (ctx.shell.vertices[e.v[0] as usize], ctx.shell.vertices[e.v[1] as usize]);
    let len = a.distance(b);
    if len < 0.2 {
        return Err(Failure::DoesNotFit("the edge is too short for a railing".into()));
    }
    let dir = (b - a) / len;
    // Inward: across the upward face it stands on, towards that face's centre.
    let up_face = e
        .faces
        .iter()
        .map(|&f| f as usize)
        .filter(|&f| ctx.g.faces[f].normal.z > 0.7)
        .max_by(|x, y| ctx.g.faces[*x].normal.z.total_cmp(&ctx.g.faces[*y].normal.z).then(y.cmp(x)));
    let mut inward = DVec3::ZERO;
    if let Some(f) = up_face {
        let c = ctx.g.faces[f].centre - a;
        let p = c - dir * c.dot(dir);
        let p = DVec3::new(p.x, p.y, 0.0);
        if p.length() > 1e-6 {
            inward = p.normalize();
        }
    }
    let setback = if ctx.cx.opts.constraints { 0.06 } else { 0.0 };
    let height = number(theta, "height_m", 1.0) as f32;
    let infill = match theta.get("infill") {
        Some(ParamValue::Text(x)) => x.clone(),
        _ => "bars".into(),
    };
    let unit = asset.unit_length_m.unwrap_or(1.2).max(0.1);
    // Corners: other railing edges at each end.
    let corner = |v: u32| -> Option<usize> {
        ctx.edge_role
            .iter()
            .find(|(id, r)| **id != s.id && r.as_str() == "railing" && ctx.shell.edges[**id].v.contains(&v))
            .map(|(id, _)| *id)
    };
    let mut start = a + inward * setback;
    let mut end = b + inward * setback;
    let mut own = [true, true];
    for (k, v) in e.v.iter().enumerate() {
        if let Some(other) = corner(*v) {
            // Meet the other railing's set-back line.
            let far = ctx.shell.edges[other].other_end(*v);
            let here = ctx.shell.vertices[*v as usize];
            let od = (ctx.shell.vertices[far as usize] - here).normalize_or_zero();
            let my_dir = if k == 0 { dir } else { -dir };
            let sin = my_dir.cross(od).z.abs();
            if sin > 0.2 && setback > 0.0 {
                // Both lines are shifted by `setback` into the slab: the corner moves along each by setback·cot(θ/2).
                let cos = my_dir.dot(od).clamped(-1.0, 1.0);
                let half = (cos.acos() / 2.0).tan().max(1e-3);
                let shift = setback / half;
                if k == 0 { start += dir * shift } else { end -= dir * shift }
            }
            own[k] = s.id < other;
        }
    }
    let p = 0.031f64;
    if !own[0] {
        start += dir * (2.0 * p + 0.004);
    }
    if !own[1] {
        end -= dir * (2.0 * p + 0.004);
    }
    // Clear of the members at its ends (a wall's beam where a balcony meets it).
    if ctx.cx.opts.constraints {
        // The end post reaches p back along the run.
        let (t0, t1) = (member_trim(ctx, s.id, e.v[0], dir, 0.04), member_trim(ctx, s.id, e.v[1], -dir, 0.04));
        if t0 > 0.0 {
            start += dir * (t0 + p + 0.005);
        }
        if t1 > 0.0 {
            end -= dir * (t1 + p + 0.005);
        }
    }
    let run = (end - start).dot(dir);
    if run < 0.1 {
        return Err(Failure::DoesNotFit("too short between its corners".into()));
    }
    let z = -inward.normalize_or(dir.cross(DVec3::Z).normalize_or(DVec3::X));
    let y = z.cross(dir).normalize();
    let rot = frame(dir, y, z);
    let n_full = crate::num::count((run / unit).floor(), MAX_UNITS);
    let rest = run - n_full as f64 * unit;
    let mut pieces: Vec<(f64, f64, bool)> = (0..n_full).map(|i| (i as f64 * unit, unit, i > 0 || own[0])).collect();
    if rest > 0.05 {
        pieces.push((n_full as f64 * unit, rest, n_full > 0 || own[0]));
    } else if let Some(last) = pieces.last_mut() {
        last.1 += rest;
    }
    let mut locals = Vec::new();
    for (x0, l, post) in pieces {
        let m = match &asset.geometry {
            Geometry::Mesh(gm) => mesh::fitted(gm, Vec3::new(l as f32, height, 0.06), false)
                .transformed(glam::Quat::IDENTITY, Vec3::new(l as f32 / 2.0, 0.0, 0.0)),
            _ => mesh::railing_unit(asset, &infill, l as f32, height, post, ctx.cx.opts.detail),
        };
        locals.push((Some(key(asset, theta, &[l as f32, height, f32::from(u8::from(post))])), m, v3(start + dir * x0)));
    }
    if own[1] {
        let mut m = Mesh::default();
        m.aabox(&asset.material("post"), Vec3::new(-0.03, 0.0, -0.03), Vec3::new(0.03, height - 0.05, 0.03));
        locals.push((Some(format!("{}|endpost|{height:.4}", asset.id)), m, v3(start + dir * run)));
    }
    commit(ctx, world, s, theta, Candidate { parts: locals, rot, hosts: ctx.edge_hosts(s.id) })
}

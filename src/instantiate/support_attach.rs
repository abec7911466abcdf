//! SupportAttach (appendix C): serves `pillar` edges. Constraints: the pillar's foot rests on a
//! supporting surface — the ground, or the highest upward face under it within `SUPPORT_REACH`
//! — within ε_s (`EPS_SUPPORT`), the shaft extended down to it; a foot with no support is
//! `floating-component`. Its boxes collide with nothing but the faces at its edge and support.

use std::collections::BTreeMap;

use geo::Polygon;
use glam::{DVec3, Vec3};

use super::placement::{Candidate, Ctx, Failure, commit, frame, key, slimmer_thetas, to_geo, v3};
use super::world::World;
use super::{Component, EPS_SUPPORT, SUPPORT_REACH};
use crate::attrs::SlotAttributes;
use crate::library::mesh::{self, number};
use crate::library::{Asset, Geometry};
use crate::params::ParamValue;

/// SupportAttach: a pillar along its edge, its foot on the supporting surface below (the
/// ground, a slab or a roof within `SUPPORT_REACH`), within ε_s.
pub(super) fn support_attach(
    ctx: &mut Ctx,
    world: &World,
    s: &SlotAttributes,
    asset: &Asset,
    theta: &BTreeMap<String, ParamValue>,
    fallback: bool,
) -> Result<Component, Failure> {
    let e = &ctx.shell.edges[s.id];
    let (mut p0, mut p1) = (ctx.shell.vertices[e.v[0] as usize], ctx.shell.vertices[e.v[1] as usize]);
    let (mut foot_v, mut top_v) = (e.v[0], e.v[1]);
    if p0.z > p1.z {
        std::mem::swap(&mut p0, &mut p1);
        std::mem::swap(&mut foot_v, &mut top_v);
    }
    let ground = ctx.g.bbox_min.z;
    let mut hosts = ctx.edge_hosts(s.id);
    // The support: the ground, or the highest upward surface under the foot.
    let mut support: Option<(f64, Option<usize>)> = None;
    if (p0.z - ground).abs() <= EPS_SUPPORT {
        support = Some((ground, None));
    }
    if support.is_none() {
        for (fi, fm) in ctx.g.faces.iter().enumerate() {
            if fm.normal.z < 0.7 {
                continue;
            }
            // The plane's height under the foot.
            let z =
                fm.centre.z - ((p0.x - fm.centre.x) * fm.normal.x + (p0.y - fm.centre.y) * fm.normal.y) / fm.normal.z;
            if z > p0.z + EPS_SUPPORT || z < p0.z - SUPPORT_REACH {
                continue;
            }
            let q = crate::geom::to_2d(DVec3::new(p0.x, p0.y, z), fm.origin, fm.u, fm.v);
            let poly = Polygon::new(to_geo(&fm.polygon[0]), fm.polygon[1..].iter().map(|r| to_geo(r)).collect());
            let inside = geo::Intersects::intersects(&poly, &geo::Point::new(q.x, q.y));
            if inside && support.is_none_or(|(best, _)| z > best) {
                support = Some((z, Some(fi)));
            }
        }
        if support.is_none() && p0.z - ground <= SUPPORT_REACH {
            support = Some((ground, None));
        }
    }
    let foot = match support {
        Some((z, face)) if ctx.cx.opts.constraints => {
            hosts.extend(face);
            // Aligned: the anchor lies on the support plane (dist ≤ ε_s by construction).
            DVec3::new(p0.x, p0.y, z)
        }
        None if ctx.cx.opts.constraints => {
            return Err(Failure::Floating(format!(
                "its foot at {:.2} m has no floor, roof or ground within {SUPPORT_REACH} m below",
                p0.z - ground
            )));
        }
        _ => p0,
    };
    let axis = p1 - foot;
    let h = axis.length();
    if h < 0.1 {
        return Err(Failure::DoesNotFit("the edge is too short for a pillar".into()));
    }
    let y = axis / h;
    // x across the shaft: in the vertical plane of a leaning pillar; for an upright one along the
    // wall it stands in (a square or H column square to its wall), else world X.
    let along_wall = e
        .faces
        .iter()
        .map(|&f| ctx.g.faces[f as usize].normal)
        .find(|n| n.z.abs() < 0.5)
        .and_then(|n| n.cross(y).try_normalize());
    let x = y.cross(DVec3::Z).cross(y).try_normalize().or(along_wall).unwrap_or(DVec3::X);
    let z = x.cross(y).normalize();
    let rot = frame(x, y, z);
    let base = match &asset.geometry {
        Geometry::Procedural { base, .. } => base.clone().unwrap_or_default(),
        _ => String::new(),
    };
    // The section asked for, then (under constraints) a slimmer one.
    let mut thetas = vec![theta.clone()];
    if ctx.cx.opts.constraints {
        thetas.extend(slimmer_thetas(asset, &["radius_or_width_m"], theta, fallback));
    }
    let mut last = Failure::DoesNotFit("no section fits".into());
    for theta in &thetas {
        let local = match &asset.geometry {
            Geometry::Mesh(m) => {
                let sz = number(theta, "radius_or_width_m", 0.15) as f32 * 2.0;
                mesh::fitted(m, Vec3::new(sz, h as f32, sz), false)
            }
            _ => mesh::pillar(asset, theta, &base, h as f32, ctx.cx.opts.detail),
        };
        // Translated so that the asset's support anchor lands on the foot, on the support.
        let t = v3(foot) - rot * Vec3::from(asset.anchor.map(|x| x as f32));
        let parts = vec![(Some(key(asset, theta, &[h as f32])), local, t)];
        match commit(ctx, world, s, theta, Candidate { parts, rot, hosts: hosts.clone() }) {
            Ok(c) => return Ok(c),
            Err(e) => last = e,
        }
    }
    Err(last)
}

//! Steps up to a door whose sill stands above the ground (a raised ground floor), at `detail
//! medium` and `high`, after every slot is placed: a flight of solid steps in front of the door,
//! as wide as it and a little more, rising from the ground at the door (the foot of the wall
//! under it, else the building's lowest point) to the sill in equal risers
//! (at most `RISER_M`) on treads of `TREAD_M`. The flight is placed under the same hard
//! constraints as a component — tested against the shell but the door and the faces around it,
//! and against every component placed — and is left out whole where it would collide. It
//! belongs to no slot: one component per door (`face_012_steps`, role `steps`; in CityJSON a
//! `BuildingInstallation` of function `stairs`), rebuilt with every build, before the surfaces'
//! trim (a plinth stops short of it).

use std::collections::BTreeSet;

use glam::{DVec3, Quat, Vec3};

use super::placement::Ctx;
use super::world::World;
use super::{Building, Component, Instance};
use crate::library::mesh::Mesh;
use crate::recipe::SlotKind;

/// The most a riser may rise, a tread's going, how far a flight reaches past the door each side (m).
const RISER_M: f64 = 0.18;
const TREAD_M: f64 = 0.3;
const SIDE_M: f64 = 0.15;
/// A door this far or less above the ground needs no step; one higher than `MAX_RISE_M` opens
/// onto something else (a balcony, an upper floor), not the ground.
const MIN_RISE_M: f64 = 0.1;
const MAX_RISE_M: f64 = 1.8;

/// The flight of steps under a door: one box a step, the lowest and longest first, in the
/// building frame. `bottom` is the middle of the door's sill, `out` the wall's outward normal in
/// plan, `along` the wall's horizontal direction, `half` half the door's width.
pub(super) fn flight(material: &str, bottom: DVec3, out: DVec3, along: DVec3, half: f64, ground: f64) -> Mesh {
    let mut m = Mesh::default();
    let rise = bottom.z - ground;
    if !(MIN_RISE_M..=MAX_RISE_M).contains(&rise) {
        return m;
    }
    let n = (rise / RISER_M).ceil().max(1.0) as usize;
    let riser = rise / n as f64;
    let rot = Quat::from_mat3(&glam::Mat3::from_cols(along.as_vec3(), DVec3::Z.as_vec3(), out.as_vec3())).normalize();
    for k in 0..n {
        // Step k (0 the lowest) from the wall out to (n − k) treads, from its riser's foot to its top.
        let reach = (n - k) as f64 * TREAD_M;
        let (z0, z1) = (ground + k as f64 * riser, ground + (k + 1) as f64 * riser);
        // 5 mm off the wall, so it stands in front of the wall rather than touching it.
        let c = DVec3::new(bottom.x, bottom.y, (z0 + z1) / 2.0) + out * (0.005 + reach / 2.0);
        let h = Vec3::new((half + SIDE_M) as f32, ((z1 - z0) / 2.0) as f32, (reach / 2.0) as f32);
        m.cuboid(material, c.as_vec3(), h, rot);
    }
    m
}

/// Adds the steps of every placed door that stands above the ground to `b`, testing each flight
/// against `world`.
pub(super) fn add(ctx: &mut Ctx, world: &mut World, b: &mut Building) {
    let shell = ctx.shell;
    let ground = ctx.g.bbox_min.z;
    let doors: Vec<usize> = b
        .components
        .iter()
        .filter(|c| c.kind == SlotKind::Face && c.role == "opening" && !c.instances.is_empty())
        .map(|c| c.slot)
        .collect();
    for f in doors {
        let fm = &ctx.g.faces[f];
        let out = DVec3::new(fm.normal.x, fm.normal.y, 0.0);
        if fm.normal.z.abs() > 0.2 || out.length() < 1e-6 {
            continue;
        }
        let out = out.normalize();
        let along = DVec3::Z.cross(out);
        let ring: Vec<DVec3> =
            shell.faces[f].rings.first().into_iter().flatten().map(|&v| shell.vertices[v as usize]).collect();
        if ring.is_empty() {
            continue;
        }
        let zmin = ring.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let (lo, hi) = ring
            .iter()
            .map(|p| (p - fm.centre).dot(along))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        let bottom = fm.centre + along * ((lo + hi) / 2.0) + DVec3::Z * (zmin - fm.centre.z);
        let bottom = bottom - out * (bottom - fm.centre).dot(out);
        // The ground in front of the door: the lowest foot of the upright faces at its sill (on a
        // sloping site the wall under a door reaches the terrain there), else the building's.
        let sill: Vec<usize> = shell.faces[f]
            .rings
            .first()
            .into_iter()
            .flatten()
            .map(|&v| v as usize)
            .filter(|&v| shell.vertices[v].z < zmin + 0.01)
            .collect();
        let here = sill
            .iter()
            .flat_map(|&v| ctx.vertex_faces[v].iter().copied())
            .filter(|&g| g != f && ctx.g.faces[g].normal.z.abs() < 0.2)
            .flat_map(|g| shell.faces[g].rings.first().into_iter().flatten().map(|&v| shell.vertices[v as usize].z))
            .fold(f64::INFINITY, f64::min);
        let ground = if here.is_finite() { here.max(ground) } else { ground };
        let m = flight("stone_ashlar", bottom, out, along, (hi - lo) / 2.0, ground);
        if m.boxes.is_empty() {
            continue;
        }
        // It may touch the door, the faces around it and the ground's own faces.
        let mut hosts: BTreeSet<usize> = BTreeSet::from([f]);
        for &v in shell.faces[f].rings.iter().flatten() {
            hosts.extend(ctx.vertex_faces[v as usize].iter().copied());
        }
        hosts.extend(ctx.g.faces.iter().enumerate().filter(|(_, g)| g.normal.z < -0.7).map(|(i, _)| i));
        if ctx.cx.opts.constraints && !world.hits(&m.boxes, &hosts, None).is_empty() {
            continue;
        }
        let idx = b.components.len();
        if ctx.cx.opts.constraints {
            world.occupy(&m.boxes, idx);
        }
        let boxes = m.boxes.clone().into();
        let instances = vec![Instance { mesh: ctx.store(None, m), rot: Quat::IDENTITY, t: Vec3::ZERO }];
        b.components.push(Component::unslotted(format!("face_{f:03}_steps"), f, "steps", instances, boxes, hosts));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flight_rises_in_equal_steps_from_the_ground_to_the_sill() {
        let (out, along) = (DVec3::new(0.0, -1.0, 0.0), DVec3::X);
        let m = flight("stone_ashlar", DVec3::new(3.5, 0.0, 0.5), out, along, 0.5, 0.0);
        // 0.5 m in risers of at most 0.18: three of 1/6 m, the lowest reaching three treads out.
        assert_eq!(m.boxes.len(), 3);
        let pts: Vec<Vec3> = m.tris.values().flatten().flatten().copied().collect();
        let top = pts.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let reach = pts.iter().map(|p| -p.y).fold(f32::MIN, f32::max);
        let (x0, x1) = pts.iter().fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
        assert!((top - 0.5).abs() < 1e-4 && pts.iter().all(|p| p.z >= -1e-4), "from the ground to the sill: {top}");
        assert!((reach - 0.905).abs() < 1e-3 && pts.iter().all(|p| -p.y >= 0.004), "in front of the wall: {reach}");
        assert!((x0 - 2.85).abs() < 1e-4 && (x1 - 4.15).abs() < 1e-4, "past the door each side: {x0} {x1}");
        // On the ground, or opening onto an upper floor: none.
        assert!(flight("stone_ashlar", DVec3::new(3.5, 0.0, 0.05), out, along, 0.5, 0.0).boxes.is_empty());
        assert!(flight("stone_ashlar", DVec3::new(3.5, 0.0, 3.0), out, along, 0.5, 0.0).boxes.is_empty());
    }
}

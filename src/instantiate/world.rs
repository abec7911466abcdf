//! The occupancy placement tests against: the shell's triangles (static) and the boxes of the
//! components placed so far, each behind a parry3d BVH (broad phase) with exact cuboid–cuboid and
//! cuboid–triangle tests (narrow phase). Boxes are shrunk by `EPS` first, so parts that only touch
//! (a post on its slab, a beam against a pillar) are not collisions; overlapping volumes are.

use std::collections::BTreeSet;
use std::sync::Arc;

use glam::Vec3;
use parry3d::bounding_volume::Aabb;
use parry3d::math::Pose;
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::details::{intersection_test_cuboid_cuboid, intersection_test_cuboid_triangle};
use parry3d::shape::{Cuboid, Triangle};

use crate::library::mesh::Obb;

/// Shrink of every box before testing (m).
pub const EPS: f32 = 2e-3;

/// What a box hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Hit {
    Face(usize),
    Component(usize),
}

pub struct World {
    shell: Arc<ShellPart>,
    boxes: Vec<(Obb, usize)>,
    box_bvh: Bvh,
}

/// The static part: the shell's triangles behind their BVH. It depends on the shell alone, so an
/// incremental build on the same shell shares its predecessor's instead of building it again.
#[derive(Debug)]
pub struct ShellPart {
    tris: Vec<(Triangle, usize)>,
    tri_bvh: Bvh,
}

fn aabb_of(o: &Obb) -> Aabb {
    let (lo, hi) = bounds(o);
    Aabb::new(lo, hi)
}

/// A box's axis-aligned bounds (min, max).
pub fn bounds(o: &Obb) -> (Vec3, Vec3) {
    o.corners().iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)))
}

fn shrunk(o: &Obb) -> Option<(Cuboid, Pose)> {
    let half = o.half - Vec3::splat(EPS);
    (half.min_element() > 0.0).then(|| (Cuboid::new(half), Pose::from_parts(o.centre, o.rot)))
}

impl World {
    /// The shell's triangles, each with its face id.
    pub fn new(tris: Vec<([Vec3; 3], usize)>) -> World {
        let tris: Vec<(Triangle, usize)> =
            tris.into_iter().map(|(t, f)| (Triangle::new(t[0], t[1], t[2]), f)).collect();
        let leaves: Vec<Aabb> = tris.iter().map(|(t, _)| t.local_aabb()).collect();
        let tri_bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
        World::on(Arc::new(ShellPart { tris, tri_bvh }))
    }

    /// An empty occupancy over a shell part built before.
    pub fn on(shell: Arc<ShellPart>) -> World {
        World { shell, boxes: Vec::new(), box_bvh: Bvh::new() }
    }

    /// Its shell part, to share with a later build on the same shell.
    pub fn shell_part(&self) -> Arc<ShellPart> {
        self.shell.clone()
    }

    /// Everything `boxes` would hit, except the faces in `hosts` and the component `me`.
    pub fn hits(&self, boxes: &[Obb], hosts: &BTreeSet<usize>, me: Option<usize>) -> BTreeSet<Hit> {
        let mut out = BTreeSet::new();
        for o in boxes {
            let Some((cub, pose)) = shrunk(o) else { continue };
            let aabb = aabb_of(o);
            let inv = pose.inverse();
            for leaf in self.shell.tri_bvh.intersect_aabb(&aabb) {
                let (tri, face) = &self.shell.tris[leaf as usize];
                if hosts.contains(face) || out.contains(&Hit::Face(*face)) {
                    continue;
                }
                if intersection_test_cuboid_triangle(&inv, &cub, tri) {
                    out.insert(Hit::Face(*face));
                }
            }
            for leaf in self.box_bvh.intersect_aabb(&aabb) {
                let (other, owner) = &self.boxes[leaf as usize];
                if Some(*owner) == me || out.contains(&Hit::Component(*owner)) {
                    continue;
                }
                let Some((c2, p2)) = shrunk(other) else { continue };
                if intersection_test_cuboid_cuboid(&pose.inv_mul(&p2), &cub, &c2) {
                    out.insert(Hit::Component(*owner));
                }
            }
        }
        out
    }

    /// The components with a box whose bounds meet the region `lo..hi`, sorted, each once.
    pub fn owners_in(&self, lo: Vec3, hi: Vec3) -> Vec<usize> {
        let q = Aabb::new(lo, hi);
        let set: BTreeSet<usize> = self.box_bvh.intersect_aabb(&q).map(|leaf| self.boxes[leaf as usize].1).collect();
        set.into_iter().collect()
    }

    /// Adds a placed component's boxes to the occupancy.
    pub fn occupy(&mut self, boxes: &[Obb], owner: usize) {
        for o in boxes {
            let i = self.boxes.len() as u32;
            self.boxes.push((*o, owner));
            self.box_bvh.insert(aabb_of(o), i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn cube(c: Vec3, h: f32) -> Obb {
        Obb { centre: c, half: Vec3::splat(h), rot: Quat::IDENTITY }
    }

    #[test]
    fn touching_is_free_overlapping_is_not() {
        let floor = vec![
            ([Vec3::new(-5.0, -5.0, 0.0), Vec3::new(5.0, -5.0, 0.0), Vec3::new(5.0, 5.0, 0.0)], 0),
            ([Vec3::new(-5.0, -5.0, 0.0), Vec3::new(5.0, 5.0, 0.0), Vec3::new(-5.0, 5.0, 0.0)], 0),
        ];
        let mut w = World::new(floor);
        let none = BTreeSet::new();
        // Standing on the floor: touches it.
        assert!(w.hits(&[cube(Vec3::new(0.0, 0.0, 0.5), 0.5)], &none, None).is_empty());
        // Sunk 10 cm into it.
        assert_eq!(w.hits(&[cube(Vec3::new(0.0, 0.0, 0.4), 0.5)], &none, None), BTreeSet::from([Hit::Face(0)]));
        // Unless the floor is its host.
        assert!(w.hits(&[cube(Vec3::new(0.0, 0.0, 0.4), 0.5)], &BTreeSet::from([0]), None).is_empty());
        w.occupy(&[cube(Vec3::new(0.0, 0.0, 0.5), 0.5)], 7);
        assert!(w.hits(&[cube(Vec3::new(1.0, 0.0, 0.5), 0.5)], &none, None).is_empty(), "side by side");
        let rot = Obb { centre: Vec3::new(1.0, 0.0, 0.5), half: Vec3::splat(0.5), rot: Quat::from_rotation_z(0.7) };
        assert_eq!(w.hits(&[rot], &none, None), BTreeSet::from([Hit::Component(7)]), "a rotated box overlapping");
        assert!(w.hits(&[rot], &none, Some(7)).is_empty(), "its own boxes");
    }
}

//! `proxybuild partition`: the paper's structure-aware remeshing for coarse real shells. Every
//! wall big enough for a window is cut into storey bands and bays with window (and, on the widest
//! ground-floor wall, door) rectangles; roofs and ground stay as they are. The result shares
//! vertices everywhere (T-junctions split, also in the untouched neighbours). Pure.

use glam::{DVec2, DVec3};

use super::facade::{Insert, hole_lines, levels, partition_holed};
use super::labelled::{Builder, LabelledShell};
use crate::geom;
use crate::graph;
use crate::shell::Shell;

#[derive(Debug, Clone, Copy)]
pub struct PartitionOptions {
    /// Storey height, metres (storey lines at multiples of it above the ground).
    pub storey: f64,
    /// Target bay width, metres.
    pub bay: f64,
    /// Smallest wall (width and height, metres) that is cut; smaller ones stay whole.
    pub min_wall: f64,
}

impl Default for PartitionOptions {
    fn default() -> Self {
        PartitionOptions { storey: 3.0, bay: 3.0, min_wall: 2.0 }
    }
}

/// Counts of what was done.
#[derive(Debug, Default, Clone, Copy, serde::Serialize)]
pub struct PartitionReport {
    pub walls_cut: usize,
    pub walls_whole: usize,
    pub windows: usize,
    pub doors: usize,
    pub faces_in: usize,
    pub faces_out: usize,
}

/// A wall is a face within 10° of vertical.
fn is_wall(n: DVec3) -> bool {
    n.z.abs() < 10f64.to_radians().sin()
}

/// Partition every wall of `shell`. Output coordinates are the shell's local frame plus `shift`.
pub fn partition_shell(
    shell: &Shell,
    name: &str,
    opts: PartitionOptions,
    shift: DVec3,
) -> (LabelledShell, PartitionReport) {
    let g = graph::build(shell);
    let mut b = Builder::default();
    let mut rep = PartitionReport { faces_in: shell.faces.len(), ..Default::default() };
    let vp = |i: u32| shell.vertices[i as usize];
    // The door goes on the widest wall standing on the ground.
    let door_wall = shell
        .faces
        .iter()
        .enumerate()
        .filter(|(i, f)| is_wall(g.faces[*i].normal) && f.rings[0].iter().any(|&v| vp(v).z < 0.3))
        .max_by(|a, b| g.faces[a.0].width_u.total_cmp(&g.faces[b.0].width_u))
        .map(|(i, _)| i);
    for (fi, f) in shell.faces.iter().enumerate() {
        let m = &g.faces[fi];
        let rings3: Vec<Vec<DVec3>> = f.rings.iter().map(|r| r.iter().map(|&v| vp(v) + shift).collect()).collect();
        if !is_wall(m.normal) || m.width_u < opts.min_wall || m.height_v < opts.min_wall {
            if is_wall(m.normal) {
                rep.walls_whole += 1;
            }
            add_whole(&mut b, &rings3, m.normal, "whole");
            continue;
        }
        rep.walls_cut += 1;
        let outer = &m.polygon[0];
        let holes = &m.polygon[1..];
        // Storey lines at absolute heights: v = (z − origin.z) / v.z on this plane.
        let vz = m.v.z.max(1e-6);
        let zmin = m.origin.z;
        let avoid_u: Vec<f64> = m.polygon.iter().flatten().map(|p| p.x).collect();
        let avoid_v: Vec<f64> = m.polygon.iter().flatten().map(|p| p.y).collect();
        let n_bays = (m.width_u / opts.bay).round().max(1.0);
        let mut us = levels(0.0, m.width_u, 0.0, m.width_u / n_bays, 0.4, &avoid_u);
        let mut vs: Vec<f64> = levels(
            zmin,
            zmin + m.height_v * vz,
            0.0,
            opts.storey,
            0.4,
            &avoid_v.iter().map(|v| zmin + v * vz).collect::<Vec<_>>(),
        )
        .into_iter()
        .map(|z| (z - zmin) / vz)
        .collect();
        hole_lines(&mut us, &mut vs, holes);
        let on_ground = zmin < 0.3;
        let door_bay = (us.len() - 1) / 2;
        let is_door_wall = door_wall == Some(fi);
        let part = partition_holed(outer, holes, us, vs, "empty_wall", |j, i, _| {
            if j == 0 && on_ground && is_door_wall && i == door_bay {
                Insert::Door { width: 1.1, height: 2.2 }
            } else {
                Insert::Window { width: 0.45, sill: 0.9, height: (opts.storey - 1.5).clamp(0.6, 1.6) }
            }
        });
        // Back to 3D, snapping to the original boundary so neighbours keep matching exactly.
        let flat: Vec<Vec<DVec2>> = m.polygon.clone();
        let to3 = |q: DVec2| -> DVec3 {
            for (r2, r3) in flat.iter().zip(&rings3) {
                for k in 0..r2.len() {
                    let (a, c) = (r2[k], r2[(k + 1) % r2.len()]);
                    if q.distance(a) < 1e-6 {
                        return r3[k];
                    }
                    let d = c - a;
                    let t = (q - a).dot(d) / d.length_squared().max(1e-300);
                    if (0.0..=1.0).contains(&t) && (a + d * t).distance(q) < 1e-6 {
                        return r3[k].lerp(r3[(k + 1) % r3.len()], t);
                    }
                }
            }
            m.origin + shift + m.u * q.x + m.v * q.y
        };
        for p in &part.pieces {
            b.face(&p.ring.iter().map(|q| to3(*q)).collect::<Vec<_>>(), p.role);
            match p.role {
                "window" => rep.windows += 1,
                "opening" => rep.doors += 1,
                _ => {}
            }
        }
    }
    let (lo, hi) = b.bounds();
    let out = b.finish(name, 1e-4 * (hi - lo).length());
    rep.faces_out = out.faces.len();
    (out, rep)
}

/// A face kept as it is; one with holes is triangulated (the output has no holes).
fn add_whole(b: &mut Builder, rings: &[Vec<DVec3>], n: DVec3, role: &'static str) {
    if rings.len() == 1 {
        b.face(&rings[0], role);
        return;
    }
    let all: Vec<DVec3> = rings.iter().flatten().copied().collect();
    for t in geom::triangulate(rings, n) {
        let tri = [all[t[0]], all[t[1]], all[t[2]]];
        let tn = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        b.face(&if tn.dot(n) < 0.0 { [tri[0], tri[2], tri[1]] } else { tri }, role);
    }
}

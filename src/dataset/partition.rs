//! `proxybuild partition`: the paper's structure-aware remeshing for coarse real shells. Every
//! wall big enough for a window is cut into storey bands and bays with window (and, on the widest
//! ground-floor wall, door) rectangles; roofs and ground stay as they are. The result shares
//! vertices everywhere (T-junctions split, also in the untouched neighbours). Pure.

use glam::{DVec2, DVec3};

use super::facade::{Fit, Insert, hole_lines, levels, partition_fitting};
use super::labelled::{Builder, LabelledShell};
use crate::geom;
use crate::graph;
use crate::num::Clamp;
use crate::shell::Shell;
use serde::Serialize;

#[derive(Debug, Clone, Copy)]
pub struct PartitionOptions {
    /// Storey height, metres (storey lines at multiples of it above the ground).
    pub storey: f64,
    /// Target bay width, metres.
    pub bay: f64,
    /// Smallest wall (width and height, metres) that is cut; smaller ones stay whole.
    pub min_wall: f64,
    /// Share of a bay's width a window takes (the rest is wall strips beside it).
    pub window_share: f64,
    /// Window height, metres; `None`: the storey height less 1.5 m (0.6–1.6 m).
    pub window_height: Option<f64>,
    /// A number of storeys ("three-storey"): the storey height becomes the eaves height over
    /// it (2–10 m), in place of `storey`.
    pub storeys: Option<u32>,
}

impl Default for PartitionOptions {
    fn default() -> Self {
        PartitionOptions {
            storey: 3.0,
            bay: 3.0,
            min_wall: 2.0,
            window_share: 0.45,
            window_height: None,
            storeys: None,
        }
    }
}

impl PartitionOptions {
    /// The window height: as given (at least 1.1 m, the shortest window on a sill the generator
    /// draws, where the storey has room for it, and at most the storey less 0.8 m), else the
    /// storey less 1.5 m (0.6–1.6 m). A window taller than 1.9 m keeps its height only where it
    /// leaves a sill of 0.5 m at most (a shop front on its stallriser); else it is 1.9 m, the
    /// tallest window on a sill the generator draws, so that the shipped network knows the cell
    /// (a 2 m cell over a 0.9 m sill strip was read as wall over a door).
    pub fn window_height(&self) -> f64 {
        match self.window_height {
            Some(h) if h > 1.9 && self.storey - 0.3 - h > 0.5 => 1.9f64.min(self.storey - 0.8).max(0.6),
            Some(h) => h.clamped(1.1f64.min(self.storey - 1.4).max(0.6), (self.storey - 0.8).max(0.6)),
            None => (self.storey - 1.5).clamped(0.6, 1.6),
        }
    }

    /// The sill: 0.9 m, lowered so a tall window keeps 0.3 m below the next storey.
    pub fn sill(&self) -> f64 {
        0.9f64.min(self.storey - 0.3 - self.window_height()).max(0.3)
    }

    /// The cache key's bits: equal options, equal cut.
    pub fn key(&self) -> [u64; 6] {
        [
            self.storey.to_bits(),
            self.bay.to_bits(),
            self.min_wall.to_bits(),
            self.window_share.to_bits(),
            self.window_height.map_or(u64::MAX, f64::to_bits),
            self.storeys.map_or(u64::MAX, u64::from),
        ]
    }
}

/// Counts of what was done.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct PartitionReport {
    pub walls_cut: usize,
    pub walls_whole: usize,
    pub windows: usize,
    pub doors: usize,
    pub faces_in: usize,
    pub faces_out: usize,
}

/// The largest wall piece taken for an opening of a subdivided facade (m²).
const MAX_OPENING_AREA: f64 = 12.0;

/// Whether `partition auto` cuts this shell: it is coarse — its walls carry no openings of their
/// own — and at least one wall is big enough to cut. A shell has openings of its own when a wall
/// has holes (LoD3 openings filling them) or a wall piece of at most 12 m², at least 0.3 m each
/// way and with four sides or more, is enclosed on every side by faces in its own plane (a window
/// cell of a subdivided facade, a window polygon welded into its wall). Coarse LoD2 walls meet only other planes: roofs, the ground, the next wall.
pub fn is_coarse(shell: &Shell, g: &graph::Graph, opts: PartitionOptions) -> bool {
    let coplanar = |a: usize, b: usize| {
        let (fa, fb) = (&g.faces[a], &g.faces[b]);
        fa.normal.dot(fb.normal) > 0.9998 && (fb.centre - fa.centre).dot(fa.normal).abs() < 0.05
    };
    let mut cuttable = false;
    for (fi, f) in shell.faces.iter().enumerate() {
        let m = &g.faces[fi];
        if !is_wall(m.normal) {
            continue;
        }
        if f.rings.len() > 1 {
            return false;
        }
        let enclosed = !f.edges.is_empty()
            && f.edges
                .iter()
                .all(|&e| shell.edges[e as usize].faces.iter().any(|&o| o as usize != fi && coplanar(fi, o as usize)));
        // An opening has four sides at least and some size; a sliver triangle that a wall was
        // split into is none.
        let opening_like = f.edges.len() >= 4 && m.width_u >= 0.3 && m.height_v >= 0.3 && m.area <= MAX_OPENING_AREA;
        if enclosed && opening_like {
            return false;
        }
        cuttable |= m.width_u >= opts.min_wall && m.height_v >= opts.min_wall;
    }
    cuttable
}

/// What the facade subdivision did to a shell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "lowercase")]
pub enum Partitioned {
    /// Not asked for (`partition off`).
    Off,
    /// The shell has openings of its own; it is left as it is.
    Detailed,
    /// Its coarse walls were cut.
    Cut(PartitionReport),
    /// It could not be cut (degenerate geometry); it is left as it is.
    Failed,
    /// Cutting it would make more cells than [`MAX_CELLS`] (a shell far larger than a building,
    /// or not in metres); it is left as it is.
    TooLarge { cells: usize },
}

/// The most storey × bay cells one shell is cut into (a 250 m block of 20 storeys has ~3,500).
pub const MAX_CELLS: usize = 20_000;

/// The shell `partition` gives the proxy: with `opts` (`None`: off), a coarse shell's walls cut
/// into storeys and bays (in the same world place, renumbered), any other shell as it is.
pub fn subdivide(shell: Shell, opts: Option<PartitionOptions>) -> (Shell, Partitioned) {
    let Some(mut opts) = opts else { return (shell, Partitioned::Off) };
    let g = graph::build(&shell);
    if let Some(n) = opts.storeys.filter(|n| *n > 0) {
        opts.storey = (eaves_height(&shell, &g) / f64::from(n)).clamped(2.0, 10.0);
    }
    if !is_coarse(&shell, &g, opts) {
        return (shell, Partitioned::Detailed);
    }
    let cells: f64 = g
        .faces
        .iter()
        .filter(|m| is_wall(m.normal) && m.width_u >= opts.min_wall && m.height_v >= opts.min_wall)
        .map(|m| (m.width_u / opts.bay).ceil() * (m.height_v / opts.storey).ceil())
        .sum();
    if cells > MAX_CELLS as f64 {
        return (shell, Partitioned::TooLarge { cells: cells as usize });
    }
    let name = shell.object.clone().unwrap_or_else(|| "shell".into());
    // Untrusted geometry: a defect in the cut must not take the engine down.
    let cut = crate::fault::catch_mut(|| {
        let (out, report) = partition_shell(&shell, &g, &name, opts, shell.origin);
        out.read_back().map(|s| (s, report))
    });
    // A cancellation is not a failed cut: it goes on up to the watchdog.
    crate::fault::checkpoint();
    match cut {
        Ok(Some((mut s, report))) if !s.faces.is_empty() => {
            s.object = shell.object.clone();
            s.provenance = shell.provenance.clone();
            (s, Partitioned::Cut(report))
        }
        _ => (shell, Partitioned::Failed),
    }
}

/// The height of the eaves above the shell's ground: the lower median of the tops of the walls
/// that stand on the ground (long walls end at the eaves, gables at the ridge).
fn eaves_height(shell: &Shell, g: &graph::Graph) -> f64 {
    let ground = shell.vertices.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
    let mut tops: Vec<f64> = shell
        .faces
        .iter()
        .enumerate()
        .filter(|(i, _)| is_wall(g.faces[*i].normal))
        .filter_map(|(_, f)| {
            let zs = f.rings.first()?.iter().map(|&v| shell.vertices[v as usize].z);
            let (lo, hi) = zs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| (a.min(z), b.max(z)));
            (lo - ground < 0.3).then_some(hi - ground)
        })
        .collect();
    tops.sort_by(f64::total_cmp);
    tops.get(tops.len().saturating_sub(1) / 2).copied().unwrap_or(3.0)
}

/// A wall is a face within 10° of vertical.
fn is_wall(n: DVec3) -> bool {
    n.z.abs() < 10f64.to_radians().sin()
}

/// Partition every wall of `shell` (with `g`, its graph). Output coordinates are the shell's
/// local frame plus `shift`.
pub fn partition_shell(
    shell: &Shell,
    g: &graph::Graph,
    name: &str,
    opts: PartitionOptions,
    shift: DVec3,
) -> (LabelledShell, PartitionReport) {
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
        crate::fault::checkpoint();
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
        // A wall off the ground and lower than a storey (above a lower roof, a gable's top) is
        // one band: a storey line through it would leave two bands too low for any window.
        let one_band = zmin >= 0.3 && m.height_v < opts.storey;
        let mut vs: Vec<f64> = levels(
            zmin,
            zmin + m.height_v * vz,
            0.0,
            if one_band { 0.0 } else { opts.storey },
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
        let part = partition_fitting(outer, holes, (us, vs), "empty_wall", Fit::Shrink, |j, i, cell| {
            if j == 0 && on_ground && is_door_wall && i == door_bay {
                Insert::Door { width: 1.1, height: 2.2 }
            } else {
                let width = window_share(opts.window_share, cell[2] - cell[0]);
                Insert::Window { width, sill: opts.sill(), height: opts.window_height() }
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

/// The share of a bay `bay` metres wide that its window takes: `share`, but at least 0.84 m
/// wide (the narrowest window the generator draws, 35% of a 2.4 m bay) where that leaves 0.25 m
/// of wall at each side, so that the shipped network knows the cell.
fn window_share(share: f64, bay: f64) -> f64 {
    share.max((0.84 / bay).min(1.0 - 0.5 / bay))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn shell(obj: &str) -> Shell {
        let opts = crate::shell::LoadOptions::default();
        let raw = crate::shell::obj::parse(std::path::Path::new("t.obj"), obj.as_bytes(), &opts).unwrap();
        crate::shell::topology::build_shell(raw.into_iter().next().unwrap(), opts.weld_relative).unwrap()
    }

    /// A 12 × 8 × 6 m box: four coarse walls, a roof, a ground.
    const BOX: &str = "v 0 0 0\nv 12 0 0\nv 12 8 0\nv 0 8 0\nv 0 0 6\nv 12 0 6\nv 12 8 6\nv 0 8 6\n\
        f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

    #[test]
    fn windows_stay_in_the_networks_range_but_shop_fronts_keep_their_height() {
        let o = |storey: f64, h: f64| PartitionOptions { storey, window_height: Some(h), ..Default::default() };
        // A tall canal-house window on a 0.9 m sill is drawn as the generator's tallest, 1.9 m.
        assert_eq!((o(3.2, 2.0).window_height(), o(3.2, 2.0).sill()), (1.9, 0.9));
        // A shop front asks for a low stallriser: it keeps its height, under the storey less 0.8 m.
        assert!((o(3.2, 2.6).window_height() - 2.4).abs() < 1e-9 && o(3.2, 2.6).sill() <= 0.5);
        assert_eq!(o(3.0, 1.4).window_height(), 1.4);
        // "many small windows" (1.0 m) are drawn 1.1 m tall where the storey has room for it.
        assert_eq!(o(2.6, 1.0).window_height(), 1.1);
        assert_eq!(o(2.2, 1.0).window_height(), 1.0);
        assert!((o(2.2, 0.7).window_height() - 0.8).abs() < 1e-9);
        // and at least 0.84 m wide, leaving 0.25 m of wall at each side.
        assert_eq!(window_share(0.4, 3.0), 0.4);
        assert!((window_share(0.4, 1.6) - 0.525).abs() < 1e-9);
        assert!((window_share(0.4, 1.0) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_coarse_box_is_cut_once_and_its_cut_is_left_alone() {
        let s = shell(BOX);
        let (cut, done) = subdivide(s, Some(PartitionOptions::default()));
        let Partitioned::Cut(r) = done else { panic!("{done:?}") };
        assert_eq!((r.walls_cut, r.doors, r.faces_in), (4, 1, 6));
        assert!(r.windows >= 8 && cut.faces.len() == r.faces_out && r.faces_out > 20, "{r:?}");
        // The cut shell has openings of its own (window cells enclosed by their wall): as a
        // detailed shell is, it is not cut again.
        let n = cut.faces.len();
        let (again, done) = subdivide(cut, Some(PartitionOptions::default()));
        assert_eq!((done, again.faces.len()), (Partitioned::Detailed, n));
        assert_eq!(subdivide(shell(BOX), None).1, Partitioned::Off);
        // Thousands of times larger (a shell in millimetres read as metres): left alone.
        let mut huge = shell(BOX);
        huge.scale(1000.0);
        assert!(
            matches!(subdivide(huge, Some(PartitionOptions::default())).1, Partitioned::TooLarge { cells } if cells > MAX_CELLS)
        );
    }

    #[test]
    fn a_wall_with_a_hole_is_detailed_and_small_walls_are_nothing_to_cut() {
        let s = shell(BOX);
        let g = graph::build(&s);
        assert!(is_coarse(&s, &g, PartitionOptions::default()));
        // Walls smaller than `min_wall` are nothing to cut.
        assert!(!is_coarse(&s, &g, PartitionOptions { min_wall: 50.0, ..Default::default() }));
        // The same box whose front wall has a window-sized hole (an LoD3 opening): detailed.
        let opts = crate::shell::LoadOptions::default();
        let mut raw = crate::shell::obj::parse(std::path::Path::new("t.obj"), BOX.as_bytes(), &opts).unwrap().remove(0);
        let base = raw.positions.len() as u32;
        raw.positions.extend([[2.0, 0.0, 1.0], [2.0, 0.0, 2.5], [3.0, 0.0, 2.5], [3.0, 0.0, 1.0]].map(DVec3::from));
        raw.faces[2].rings.push((base..base + 4).collect());
        let holed = crate::shell::topology::build_shell(raw, opts.weld_relative).unwrap();
        assert_eq!(holed.faces[2].rings.len(), 2, "the hole is kept");
        assert!(!is_coarse(&holed, &graph::build(&holed), PartitionOptions::default()));
        assert_eq!(subdivide(holed, Some(PartitionOptions::default())).1, Partitioned::Detailed);
    }
}

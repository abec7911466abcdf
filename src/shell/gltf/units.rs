//! A glTF scene's top-level objects as buildings: which way is up, and which objects are whole
//! buildings and which are parts of one.

use std::path::Path;

use glam::DVec3;

use super::Soup;
use crate::shell::UpAxis;
use crate::shell::up::{self, UpDetection};

/// Turns the soup Z up. glTF says Y is up, and that is the default; under `up auto` a file whose
/// shape says Z (footprint at the bottom of its Z, roof slopes on top: `shell::up`) is read as
/// drawn, since city and GIS exports often write their content Z up against the rule. `up y` and
/// `up z` say which. Returns the detection, when one was made.
pub(super) fn orient(soup: &mut Soup, axis: UpAxis) -> Option<UpDetection> {
    let detection = (axis == UpAxis::Auto).then(|| {
        let faces: Vec<Vec<Vec<u32>>> = soup.triangles.iter().map(|t| vec![t.to_vec()]).collect();
        up::detect_declared(&soup.positions, &faces, UpAxis::Y)
    });
    if detection.map_or(axis, |d| d.axis) != UpAxis::Z {
        soup.positions.iter_mut().for_each(|p| *p = up::y_to_z(*p));
    }
    detection
}

/// Which shell each top-level object went to.
pub(super) struct Grouping {
    /// Per object: its shell, numbered in order of their first object.
    pub group: Vec<usize>,
    /// Per shell: the object that names it (its whole building, else its first part).
    pub leader: Vec<usize>,
    /// Per object: whether it is a whole building by itself.
    pub whole: Vec<bool>,
    /// Parts that touched more than one building: the part, the buildings, the one it joined.
    pub ambiguous: Vec<(usize, Vec<usize>, usize)>,
}

/// The share of its bounding box's footprint an object's up-facing area must cover, and of its
/// box's sides its near-vertical area, to be a whole building (walls and a roof of its own). A
/// box building covers both fully, a round tower 78% of its sides; a roof node has no walls, a
/// walls node no roof, and a roof with its gable ends covers at most a quarter of its box's sides.
const WHOLE_SHARE: f64 = 0.3;
/// A whole-looking object standing on a building (a chimney, a dormer exported alone) whose
/// footprint is at most this share of that building's and inside it is a part of it.
const ON_TOP_SHARE: f64 = 0.25;

/// Bounding box and areas of one object.
#[derive(Clone, Copy)]
struct Extent {
    lo: DVec3,
    hi: DVec3,
    /// Area of the near-vertical triangles (|n·z| < 0.2).
    vertical: f64,
    /// Projected (plan) area of the up-facing triangles (n·z > 0.3).
    up_plan: f64,
}

impl Extent {
    fn footprint(&self) -> f64 {
        let d = self.hi - self.lo;
        d.x * d.y
    }
    fn is_whole(&self) -> bool {
        let d = self.hi - self.lo;
        let (plan, sides) = (d.x * d.y, 2.0 * (d.x + d.y) * d.z);
        plan > 0.0 && sides > 0.0 && self.up_plan >= WHOLE_SHARE * plan && self.vertical >= WHOLE_SHARE * sides
    }
    fn touches(&self, o: &Extent, tol: f64) -> bool {
        (self.lo - DVec3::splat(tol)).cmple(o.hi).all() && (o.lo - DVec3::splat(tol)).cmple(self.hi).all()
    }
    /// Volume of the two boxes' overlap, each grown by `tol` (so touching faces overlap).
    fn overlap(&self, o: &Extent, tol: f64) -> f64 {
        let d = (self.hi.min(o.hi) - self.lo.max(o.lo) + DVec3::splat(2.0 * tol)).max(DVec3::ZERO);
        d.x * d.y * d.z
    }
    fn plan_inside(&self, o: &Extent, tol: f64) -> bool {
        self.lo.x + tol >= o.lo.x && self.lo.y + tol >= o.lo.y && self.hi.x <= o.hi.x + tol && self.hi.y <= o.hi.y + tol
    }
}

fn extents(soup: &Soup) -> Vec<Option<Extent>> {
    let n = soup.unit_names.len();
    let mut e: Vec<Option<Extent>> = vec![None; n];
    for (k, t) in soup.triangles.iter().enumerate() {
        let u = soup.unit_of[k] as usize;
        let p = t.map(|i| soup.positions[i as usize]);
        let x = e[u].get_or_insert(Extent { lo: p[0], hi: p[0], vertical: 0.0, up_plan: 0.0 });
        for q in p {
            x.lo = x.lo.min(q);
            x.hi = x.hi.max(q);
        }
        let a = (p[1] - p[0]).cross(p[2] - p[0]) * 0.5;
        let (len, nz) = (a.length(), a.normalize_or_zero().z);
        if nz.abs() < 0.2 {
            x.vertical += len;
        }
        if nz > 0.3 {
            x.up_plan += a.z;
        }
    }
    e
}

/// Which shell each top-level object goes to. An object with walls and a roof of its own
/// ([`Extent::is_whole`]) is a whole building and keeps its shell even where it touches others
/// (terraced houses touch); one that is not (a roof, a walls node, the windows), or a small one
/// standing on a building, joins the building whose box it overlaps most among those it touches;
/// parts touching no building join the parts they touch. A shell never holds two buildings.
pub(super) fn group_units(soup: &Soup) -> Grouping {
    let ext = extents(soup);
    let n = ext.len();
    let size = ext.iter().flatten().map(|e| (e.hi - e.lo).length()).fold(0.0, f64::max);
    let tol = 1e-4 * size;
    // Pairs of objects whose boxes touch: a sweep along x compares only overlapping x ranges.
    let mut order: Vec<usize> = (0..n).filter(|&u| ext[u].is_some()).collect();
    order.sort_by(|&a, &b| ext[a].map(|e| e.lo.x).unwrap_or(0.0).total_cmp(&ext[b].map(|e| e.lo.x).unwrap_or(0.0)));
    let mut touching: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut active: Vec<(usize, Extent)> = Vec::new();
    for &u in &order {
        let Some(eu) = ext[u] else { continue };
        active.retain(|(_, ev)| ev.hi.x + tol >= eu.lo.x);
        for (v, ev) in &active {
            if eu.touches(ev, tol) {
                touching[u].push(*v);
                touching[*v].push(u);
            }
        }
        active.push((u, eu));
    }
    touching.iter_mut().for_each(|t| t.sort_unstable());
    let looks_whole: Vec<bool> = ext.iter().map(|e| e.is_some_and(|e| e.is_whole())).collect();
    // A whole-looking object on a building much larger than itself is a part of it.
    let whole: Vec<bool> = (0..n)
        .map(|u| {
            looks_whole[u]
                && !touching[u].iter().any(|&v| match (ext[u], ext[v]) {
                    (Some(a), Some(b)) => {
                        looks_whole[v] && a.footprint() <= ON_TOP_SHARE * b.footprint() && a.plan_inside(&b, tol)
                    }
                    _ => false,
                })
        })
        .collect();
    let mut sets = Sets::new(&whole);
    let mut ambiguous = Vec::new();
    // Each part joins the building it overlaps most.
    for u in (0..n).filter(|&u| !whole[u]) {
        let Some(eu) = ext[u] else { continue };
        let near: Vec<usize> = touching[u].iter().copied().filter(|&v| whole[v]).collect();
        let best = near.iter().copied().fold(None, |best: Option<(usize, f64)>, v| {
            let o = ext[v].map_or(0.0, |ev| eu.overlap(&ev, tol));
            match best {
                Some((_, b)) if b >= o => best,
                _ => Some((v, o)),
            }
        });
        if let Some((v, _)) = best {
            sets.join(u, v);
            if near.len() > 1 {
                ambiguous.push((u, near, v));
            }
        }
    }
    // Parts next to no building join the parts they touch (a building all in parts).
    for u in (0..n).filter(|&u| !whole[u]) {
        if touching[u].iter().any(|&v| whole[v]) {
            continue;
        }
        for &v in &touching[u] {
            if !whole[v] {
                sets.join(u, v);
            }
        }
    }
    let mut id = vec![usize::MAX; n];
    let mut leader = Vec::new();
    let mut group = Vec::with_capacity(n);
    for u in 0..n {
        let r = sets.find(u);
        if id[r] == usize::MAX {
            id[r] = leader.len();
            leader.push(u);
        }
        group.push(id[r]);
    }
    for u in 0..n {
        if whole[u] {
            leader[group[u]] = u;
        }
    }
    Grouping { group, leader, whole, ambiguous }
}

/// Union–find over the objects that never puts two whole buildings in one set.
struct Sets {
    parent: Vec<usize>,
    has_whole: Vec<bool>,
}

impl Sets {
    fn new(whole: &[bool]) -> Sets {
        Sets { parent: (0..whole.len()).collect(), has_whole: whole.to_vec() }
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }
    /// Joins the sets of `a` and `b` unless both hold a building.
    fn join(&mut self, a: usize, b: usize) {
        let (a, b) = (self.find(a), self.find(b));
        if a == b || (self.has_whole[a] && self.has_whole[b]) {
            return;
        }
        let (lo, hi) = (a.min(b), a.max(b));
        self.parent[hi] = lo;
        self.has_whole[lo] |= self.has_whole[hi];
    }
}

/// Says on the log what was joined: how many part objects joined which buildings (info), and a
/// warning naming each part that touched several buildings and the one it joined.
pub(super) fn log_joined(path: &Path, soup: &Soup, g: &Grouping) {
    let name = |u: usize| soup.unit_names[u].as_str();
    let shells = g.leader.len();
    let joined: Vec<usize> = (0..g.group.len()).filter(|&u| g.leader[g.group[u]] != u).collect();
    if !joined.is_empty() {
        let mut into: Vec<usize> = joined.iter().map(|&u| g.group[u]).collect();
        into.sort_unstable();
        into.dedup();
        let into_count = into.len();
        let examples: Vec<String> =
            joined.iter().take(8).map(|&u| format!("'{}' → '{}'", name(u), name(g.leader[g.group[u]]))).collect();
        let more = if joined.len() > 8 { format!(", and {} more", joined.len() - 8) } else { String::new() };
        tracing::info!(
            "{}: {} of {} nodes are parts of a building (no walls and roof of their own), joined into {} shells of {}: {}{more}",
            path.display(),
            joined.len(),
            g.group.len(),
            into_count,
            shells,
            examples.join(", ")
        );
    }
    for (u, near, v) in &g.ambiguous {
        let names: Vec<String> = near.iter().map(|&w| format!("'{}'", name(w))).collect();
        tracing::warn!(
            "{}: node '{}' (not a whole building) touches the buildings {}; it joined '{}', the one it overlaps most",
            path.display(),
            name(*u),
            names.join(", "),
            name(*v)
        );
    }
    let wholes = g.whole.iter().filter(|w| **w).count();
    let parts_only = g.leader.iter().filter(|&&l| !g.whole[l]).count();
    if wholes > 0 && parts_only > 0 {
        tracing::info!(
            "{}: {parts_only} shells are made of parts only (nodes with no walls and roof of their own, touching no whole building)",
            path.display()
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Triangles of an axis-aligned box (Z up) from `lo` to `hi`; `sides` picks which: walls,
    /// top, bottom.
    fn cuboid(lo: [f64; 3], hi: [f64; 3], walls: bool, top: bool, bottom: bool) -> Vec<[DVec3; 3]> {
        let c = |i: usize| {
            DVec3::new(
                if i & 1 != 0 { hi[0] } else { lo[0] },
                if i & 2 != 0 { hi[1] } else { lo[1] },
                if i & 4 != 0 { hi[2] } else { lo[2] },
            )
        };
        let mut quads = Vec::new();
        if walls {
            quads.extend([[0, 1, 5, 4], [1, 3, 7, 5], [3, 2, 6, 7], [2, 0, 4, 6]]);
        }
        if top {
            quads.push([4, 5, 7, 6]);
        }
        if bottom {
            quads.push([0, 2, 3, 1]);
        }
        quads.iter().flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]]).collect()
    }

    fn soup(units: &[(&str, Vec<[DVec3; 3]>)]) -> Soup {
        let mut s = Soup::default();
        for (u, (name, tris)) in units.iter().enumerate() {
            s.unit_names.push(name.to_string());
            s.node_names.push(name.to_string());
            for t in tris {
                let base = s.positions.len() as u32;
                s.positions.extend(t);
                s.triangles.push([base, base + 1, base + 2]);
                s.node_of.push(u as u32);
                s.material_of.push(None);
                s.unit_of.push(u as u32);
            }
        }
        s
    }

    #[test]
    fn touching_buildings_stay_apart_and_parts_join_the_one_they_overlap_most() {
        let s = soup(&[
            // Two terraced houses sharing a party wall, and a third one along the row.
            ("a", cuboid([0.0, 0.0, 0.0], [6.0, 10.0, 9.0], true, true, true)),
            ("b", cuboid([6.0, 0.0, 0.0], [12.0, 10.0, 7.0], true, true, true)),
            ("c", cuboid([12.0, 0.0, 0.0], [18.0, 10.0, 8.0], true, true, false)),
            // A chimney on b (walls and a top of its own, but small and on b).
            ("chimney", cuboid([8.0, 4.0, 7.0], [8.6, 4.6, 8.5], true, true, false)),
            // c's roof as a node of its own (a top and a soffit), spilling 0.2 m over b: it
            // touches both.
            ("roof c", cuboid([11.8, 0.0, 6.5], [18.0, 10.0, 8.3], false, true, true)),
            // A building in parts, apart from the row: its walls, and its roof.
            ("d walls", cuboid([30.0, 0.0, 0.0], [36.0, 8.0, 6.0], true, false, false)),
            ("d roof", cuboid([30.0, 0.0, 6.0], [36.0, 8.0, 6.0], false, true, false)),
        ]);
        let g = group_units(&s);
        assert_eq!(g.whole, [true, true, true, false, false, false, false]);
        assert_eq!(g.group, [0, 1, 2, 1, 2, 3, 3]);
        assert_eq!(g.leader, [0, 1, 2, 5]);
        assert_eq!(g.ambiguous, vec![(4, vec![1, 2], 2)], "the roof touched b and c and joined c");
    }

    #[test]
    fn a_roof_alone_and_walls_alone_are_not_whole_buildings() {
        let roof = Extent { lo: DVec3::ZERO, hi: DVec3::new(8.0, 8.0, 4.0), vertical: 32.0, up_plan: 64.0 };
        // Its gable ends (2 × 8 × 4 / 2) are a quarter of its box's sides.
        assert!(!roof.is_whole());
        let house = Extent { vertical: 2.0 * 16.0 * 6.0 + 32.0, ..roof };
        assert!(house.is_whole());
        let walls = Extent { up_plan: 0.0, ..house };
        assert!(!walls.is_whole());
    }
}

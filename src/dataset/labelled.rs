//! Labelled shells: faces and edges with their true roles, assembled from polygons and labelled
//! segments, made T-junction free with the loader's own splitting, and written as an OBJ shell
//! plus `NAME.labels.json`. Pure except [`LabelledShell::write`].

use std::collections::HashMap;

use rustc_hash::FxHashMap;
use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;
use serde::Serialize;

use crate::num::Clamp;
use crate::shell::topology::split_tjunctions;

/// A face being built: outer ring, hole rings, role.
type BuilderFace = (Vec<u32>, Vec<Vec<u32>>, &'static str);

/// Builds a labelled shell. Vertices closer than 1e-5 m are one.
#[derive(Default)]
pub struct Builder {
    points: Vec<DVec3>,
    grid: FxHashMap<[i64; 3], Vec<u32>>,
    faces: Vec<BuilderFace>,
    /// Segments whose edges take a role: (from, to, role).
    segments: Vec<(DVec3, DVec3, &'static str)>,
    wires: Vec<(Vec<u32>, &'static str)>,
    /// Write every face as triangles (earcut), as triangulated real data comes.
    pub triangulate: bool,
    /// Give the OBJ's faces materials by what they are made of (`usemtl wall`, `glass`, `door`,
    /// `roof`, `floor`), as modelling tools export them: the loader then merges a triangulated
    /// wall's triangles without its windows'.
    pub materials: bool,
    /// Weld vertices closer than this many tolerances in `finish`, as the loader will after
    /// the shell is moved (the generator); `None` keeps every vertex (the partitioner, whose
    /// vertices come from a shell that is already welded).
    pub weld_margin: Option<f64>,
}

const MERGE: f64 = 1e-5;

#[derive(Debug, Clone, Serialize)]
pub struct EdgeLabel {
    pub v: [u32; 2],
    pub role: &'static str,
}

/// The labels file: a role per face in file order; a role per edge by its vertex pair (0-based
/// indices into the OBJ's `v` list, smaller first), in the loader's edge order.
#[derive(Debug, Clone, Serialize)]
pub struct Labels {
    pub faces: Vec<&'static str>,
    pub edges: Vec<EdgeLabel>,
}

/// A labels file as read back (owned strings).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct LabelsIn {
    pub faces: Vec<String>,
    pub edges: Vec<EdgeLabelIn>,
}

#[derive(Debug, Clone, serde::Deserialize)]
pub struct EdgeLabelIn {
    pub v: [u32; 2],
    pub role: String,
}

impl LabelsIn {
    /// The roles of a loaded shell's faces and edges, by its ids: faces through their input
    /// index, edges through their file vertex pair (`null` where the file has none).
    pub fn for_shell(&self, shell: &crate::shell::Shell) -> Result<(Vec<String>, Vec<String>), String> {
        let mut faces = Vec::with_capacity(shell.faces.len());
        for f in &shell.faces {
            let role = self.faces.get(f.input_index).ok_or_else(|| {
                format!(
                    "has {} face labels but the shell has a face {} (labels are for another shell?)",
                    self.faces.len(),
                    f.input_index
                )
            })?;
            faces.push(role.clone());
        }
        let by_pair: HashMap<[u32; 2], &str> =
            self.edges.iter().map(|e| ([e.v[0].min(e.v[1]), e.v[0].max(e.v[1])], e.role.as_str())).collect();
        let edges = shell
            .edges
            .iter()
            .map(|e| {
                let (a, b) = (shell.input_vertex[e.v[0] as usize], shell.input_vertex[e.v[1] as usize]);
                by_pair.get(&[a.min(b), a.max(b)]).copied().unwrap_or("null").to_string()
            })
            .collect();
        Ok((faces, edges))
    }
}

/// A finished labelled shell.
#[derive(Debug, Clone)]
pub struct LabelledShell {
    pub name: String,
    pub points: Vec<DVec3>,
    /// Outer rings.
    pub faces: Vec<Vec<u32>>,
    /// Each face's hole rings (parallel to `faces`; empty for most). A shell with holes is
    /// written as CityJSON, since OBJ cannot hold them.
    pub holes: Vec<Vec<Vec<u32>>>,
    /// Write `usemtl` lines by face role (see [`Builder::materials`]).
    pub materials: bool,
    /// Free-standing polylines (OBJ `l`), two vertices each.
    pub wires: Vec<[u32; 2]>,
    pub labels: Labels,
}

impl LabelledShell {
    /// The shell as the loader reads this shell's OBJ text (default options).
    pub fn read_back(&self) -> Option<crate::shell::Shell> {
        // Generated shells are Z up by construction: no detection.
        let opts = crate::shell::LoadOptions { up: crate::shell::UpAxis::Z, ..Default::default() };
        let path = std::path::PathBuf::from(self.file_name());
        let raw = if self.has_holes() {
            crate::shell::cityjson::parse(&path, self.cityjson_text().0.as_bytes(), &opts)
        } else {
            crate::shell::obj::parse(&path, self.obj_text().as_bytes(), &opts)
        }
        .ok()?
        .into_iter()
        .next()?;
        crate::shell::topology::build_shell(raw, opts.weld_relative).ok()
    }
}

impl Builder {
    pub fn vertex(&mut self, p: DVec3) -> u32 {
        let key = |p: DVec3| {
            let q = (p / MERGE).round();
            [q.x as i64, q.y as i64, q.z as i64]
        };
        let k = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = self.grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        for &i in list {
                            if self.points[i as usize].distance(p) <= MERGE {
                                return i;
                            }
                        }
                    }
                }
            }
        }
        let i = self.points.len() as u32;
        self.points.push(p);
        self.grid.entry(k).or_default().push(i);
        i
    }

    /// A planar polygon (outer ring, no holes) with a face role. Consecutive repeats are dropped;
    /// a ring of fewer than 3 vertices is ignored.
    pub fn face(&mut self, ring: &[DVec3], role: &'static str) {
        self.face_with_holes(ring, &[], role);
    }

    /// A planar polygon with holes (wound opposite to the outer ring), as LoD3 walls around
    /// their windows are. A hole of fewer than 3 vertices is ignored.
    pub fn face_with_holes(&mut self, ring: &[DVec3], holes: &[Vec<DVec3>], role: &'static str) {
        let r = self.ring(ring);
        if r.len() >= 3 {
            let holes = holes.iter().map(|h| self.ring(h)).filter(|h| h.len() >= 3).collect();
            self.faces.push((r, holes, role));
        }
    }

    fn ring(&mut self, ring: &[DVec3]) -> Vec<u32> {
        let mut r: Vec<u32> = Vec::with_capacity(ring.len());
        for p in ring {
            let v = self.vertex(*p);
            if r.last() != Some(&v) {
                r.push(v);
            }
        }
        while r.len() > 1 && r.first() == r.last() {
            r.pop();
        }
        r
    }

    /// Give every face edge lying along segment a–b this edge role.
    pub fn label(&mut self, a: DVec3, b: DVec3, role: &'static str) {
        self.segments.push((a, b, role));
    }

    /// A free-standing edge (porch post, …) with its role.
    pub fn wire(&mut self, a: DVec3, b: DVec3, role: &'static str) {
        let (i, j) = (self.vertex(a), self.vertex(b));
        if i != j {
            self.wires.push((vec![i, j], role));
            self.segments.push((a, b, role));
        }
    }

    /// Leave out `n` random faces among those with one of `roles` (an open shell, as real data
    /// often is: the remaining faces keep their labels, the edges around the gap become borders).
    pub fn drop_faces(&mut self, rng: &mut impl rand::Rng, n: usize, roles: &[&str]) {
        for _ in 0..n {
            let candidates: Vec<usize> = (0..self.faces.len()).filter(|&i| roles.contains(&self.faces[i].2)).collect();
            if candidates.len() < 2 {
                return;
            }
            let k = candidates[rng.random_range(0..candidates.len())];
            self.faces.remove(k);
        }
    }

    /// Put an extra vertex in the middle of one edge of a `share` of the faces (real shells carry
    /// vertices of neighbours and of old edits); `finish` splits the neighbour's ring there too.
    pub fn split_edges(&mut self, rng: &mut impl rand::Rng, share: f64) {
        for f in 0..self.faces.len() {
            if !rng.random_bool(share) {
                continue;
            }
            let ring = self.faces[f].0.clone();
            let k = rng.random_range(0..ring.len());
            let (a, b) = (self.points[ring[k] as usize], self.points[ring[(k + 1) % ring.len()] as usize]);
            if a.distance(b) < 0.5 {
                continue;
            }
            let t = rng.random_range(0.3..0.7);
            let v = self.vertex(a.lerp(b, t));
            self.faces[f].0.insert(k + 1, v);
        }
    }

    /// Largest distance in plan (XY) of a vertex from `c`.
    pub fn max_plan_distance(&self, c: DVec3) -> f64 {
        self.points.iter().map(|p| (p.truncate() - c.truncate()).length()).fold(0.0, f64::max)
    }

    /// Bounding box of the vertices so far.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        crate::shell::bounds(self.points.iter().copied())
    }

    /// Split T-junctions (as the loader would), number edges as the loader does, label them.
    pub fn finish(self, name: &str, tol: f64) -> LabelledShell {
        let Builder { points, faces, segments, wires, triangulate, weld_margin, materials, .. } = self;
        // Weld as the loader will (with a margin): vertices closer than weld_margin·tol become one, and
        // faces left with fewer than 3 distinct vertices go.
        let mut used = vec![false; points.len()];
        for i in faces
            .iter()
            .flat_map(|f| f.0.iter().chain(f.1.iter().flatten()))
            .chain(wires.iter().flat_map(|w| w.0.iter()))
        {
            used[*i as usize] = true;
        }
        let rep = match weld_margin {
            Some(m) => crate::shell::topology::weld(&points, &used, m * tol),
            None => (0..points.len() as u32).collect(),
        };
        let remap = |r: &[u32]| -> Vec<u32> {
            let mut out: Vec<u32> = Vec::with_capacity(r.len());
            for &i in r {
                let v = rep[i as usize];
                if out.last() != Some(&v) {
                    out.push(v);
                }
            }
            while out.len() > 1 && out.first() == out.last() {
                out.pop();
            }
            out
        };
        // Every face as its rings (outer first, then holes).
        let mut polys: Vec<Vec<Vec<u32>>> = Vec::with_capacity(faces.len());
        let mut face_roles: Vec<&'static str> = Vec::with_capacity(faces.len());
        for (r, holes, role) in &faces {
            let r = remap(r);
            if r.len() >= 3 {
                let mut rings = vec![r];
                rings.extend(holes.iter().map(|h| remap(h)).filter(|h| h.len() >= 3));
                polys.push(rings);
                face_roles.push(role);
            }
        }
        let mut lines: Vec<Vec<u32>> = wires.iter().map(|w| remap(&w.0)).filter(|w| w.len() >= 2).collect();
        // Only vertices still on a face or wire take part in splitting.
        let mut in_use = vec![false; points.len()];
        for i in polys.iter().flatten().flatten().chain(lines.iter().flatten()) {
            in_use[*i as usize] = true;
        }
        if triangulate {
            // Split first, so the triangles take the T-junction vertices as corners.
            let mut refs: Vec<&mut Vec<u32>> = polys.iter_mut().flatten().collect();
            split_tjunctions(&points, &in_use, &mut refs, &mut lines, tol);
            let mut tri_polys = Vec::new();
            let mut tri_roles = Vec::new();
            for (rings, role) in polys.iter().zip(&face_roles) {
                let all: Vec<u32> = rings.iter().flatten().copied().collect();
                let pts: Vec<DVec3> = all.iter().map(|&i| points[i as usize]).collect();
                let ring_pts: Vec<Vec<DVec3>> =
                    rings.iter().map(|r| r.iter().map(|&i| points[i as usize]).collect()).collect();
                let n = crate::geom::ring_area_vector2(&ring_pts[0]).normalize_or_zero();
                for t in crate::geom::triangulate(&ring_pts, n) {
                    let tn = (pts[t[1]] - pts[t[0]]).cross(pts[t[2]] - pts[t[0]]);
                    // Keep the face's orientation (outward normals).
                    let t = if tn.dot(n) < 0.0 { [t[0], t[2], t[1]] } else { t };
                    tri_polys.push(vec![vec![all[t[0]], all[t[1]], all[t[2]]]]);
                    tri_roles.push(*role);
                }
            }
            polys = tri_polys;
            face_roles = tri_roles;
        }
        // Split T-junctions as the loader will. A face left with no area (a collinear triangle
        // from earcut, a thin triangle whose apex lands on its base) is one the loader would drop:
        // leave it out and split again, since its removal can uncover another T-junction.
        for _ in 0..4 {
            let mut refs: Vec<&mut Vec<u32>> = polys.iter_mut().flatten().collect();
            split_tjunctions(&points, &in_use, &mut refs, &mut lines, tol);
            let keep: Vec<bool> = polys.iter().map(|r| has_area(&points, r, tol)).collect();
            if keep.iter().all(|k| *k) {
                break;
            }
            tracing::debug!("{name}: {} face(s) without area left out", keep.iter().filter(|k| !**k).count());
            let mut k = keep.iter();
            polys.retain(|_| *k.next().unwrap_or(&true));
            let mut k = keep.iter();
            face_roles.retain(|_| *k.next().unwrap_or(&true));
        }
        // Keep only the vertices still used, in their order.
        let mut new_id = vec![u32::MAX; points.len()];
        let mut kept = Vec::new();
        for i in polys.iter().flatten().flatten().chain(lines.iter().flatten()) {
            if new_id[*i as usize] == u32::MAX {
                new_id[*i as usize] = 0;
            }
        }
        for (i, id) in new_id.iter_mut().enumerate() {
            if *id == 0 {
                *id = kept.len() as u32;
                kept.push(points[i]);
            }
        }
        let points = kept;
        for i in polys.iter_mut().flatten().flatten().chain(lines.iter_mut().flatten()) {
            *i = new_id[*i as usize];
        }
        let role_of = |a: u32, b: u32| -> &'static str {
            let (pa, pb) = (points[a as usize], points[b as usize]);
            for (s, t, role) in &segments {
                if on_segment(pa, *s, *t, tol) && on_segment(pb, *s, *t, tol) {
                    return role;
                }
            }
            "null"
        };
        let mut seen: HashMap<[u32; 2], ()> = HashMap::new();
        let mut edges = Vec::new();
        let mut push = |a: u32, b: u32, edges: &mut Vec<EdgeLabel>| {
            let v = [a.min(b), a.max(b)];
            if seen.insert(v, ()).is_none() {
                edges.push(EdgeLabel { v, role: role_of(a, b) });
            }
        };
        for r in polys.iter().flatten() {
            for k in 0..r.len() {
                push(r[k], r[(k + 1) % r.len()], &mut edges);
            }
        }
        let mut wire_pairs = Vec::new();
        for l in &lines {
            for w in l.windows(2) {
                push(w[0], w[1], &mut edges);
                wire_pairs.push([w[0], w[1]]);
            }
        }
        let mut rings = Vec::with_capacity(polys.len());
        let mut holes = Vec::with_capacity(polys.len());
        for mut p in polys {
            let hs = p.split_off(1);
            rings.push(p.pop().unwrap_or_default());
            holes.push(hs);
        }
        LabelledShell {
            name: name.to_string(),
            points,
            wires: wire_pairs,
            labels: Labels { faces: face_roles, edges },
            faces: rings,
            holes,
            materials,
        }
    }
}

/// Whether a face has more area than the loader's zero-area threshold (tol², with a margin).
fn has_area(points: &[DVec3], rings: &[Vec<u32>], tol: f64) -> bool {
    let pts: Vec<Vec<DVec3>> = rings.iter().map(|r| r.iter().map(|&i| points[i as usize]).collect()).collect();
    crate::geom::polygon_props(&pts).is_some_and(|(_, area, _)| area > 4.0 * tol * tol)
}

/// Whether p lies on segment s–t within `tol`.
fn on_segment(p: DVec3, s: DVec3, t: DVec3, tol: f64) -> bool {
    let d = t - s;
    let l2 = d.length_squared();
    if l2 == 0.0 {
        return p.distance(s) <= tol;
    }
    let u = ((p - s).dot(d) / l2).clamped(0.0, 1.0);
    (s + d * u).distance(p) <= tol && (p - s).dot(d) >= -tol * d.length() && (p - t).dot(d) <= tol * d.length()
}

/// The material a face of this role is made of, as a modelling tool would name it.
fn material_of(role: &str) -> &'static str {
    match role {
        "window" => "glass",
        "opening" => "door",
        "flat_roof" | "sloped_roof" => "roof",
        "floor" => "floor",
        _ => "wall",
    }
}

/// A coordinate printed to 1e-6 m, without trailing zeros, so files are byte-stable.
fn num(x: f64) -> String {
    let r = (x * 1e6).round() / 1e6;
    let r = if r == 0.0 { 0.0 } else { r };
    let s = format!("{r:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

impl LabelledShell {
    pub fn obj_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# proxybuild generated shell {}: Z up, metres; labels in {}.labels.json",
            self.name, self.name
        );
        self.obj_block(&mut s, 0);
        s
    }

    /// Append `o NAME`, its vertices and faces (outer rings: OBJ has no holes; a shell with holes
    /// is written by [`Self::write`] as CityJSON), numbering vertices after `offset` earlier ones.
    pub fn obj_block(&self, s: &mut String, offset: usize) {
        let _ = writeln!(s, "o {}", self.name);
        for p in &self.points {
            let _ = writeln!(s, "v {} {} {}", num(p.x), num(p.y), num(p.z));
        }
        let mut current = None;
        for (f, role) in self.faces.iter().zip(&self.labels.faces) {
            let m = material_of(role);
            if self.materials && current != Some(m) {
                let _ = writeln!(s, "usemtl {m}");
                current = Some(m);
            }
            s.push('f');
            for i in f {
                let _ = write!(s, " {}", *i as usize + 1 + offset);
            }
            s.push('\n');
        }
        for w in &self.wires {
            let _ = writeln!(s, "l {} {}", w[0] as usize + 1 + offset, w[1] as usize + 1 + offset);
        }
    }

    /// Whether a face has holes (the shell is then written as CityJSON).
    pub fn has_holes(&self) -> bool {
        self.holes.iter().any(|h| !h.is_empty())
    }

    /// The shell's file name: `NAME.obj`, or `NAME.city.json` when a face has holes.
    pub fn file_name(&self) -> String {
        if self.has_holes() { format!("{}.city.json", self.name) } else { format!("{}.obj", self.name) }
    }

    /// The shell as CityJSON 2.0: one `Building` with one LoD3 `MultiSurface`, vertices in
    /// the order the faces first use them (the order the reader gives them), quantised to
    /// 1e-6 m as the OBJ text is. Also the labels, their edge vertex pairs in that order.
    /// Free-standing wires have no place in a MultiSurface and are left out.
    pub fn cityjson_text(&self) -> (String, Labels) {
        let mut order = vec![u32::MAX; self.points.len()];
        let mut verts: Vec<[i64; 3]> = Vec::new();
        let q = |x: f64| (x * 1e6).round() as i64;
        let mut boundaries = Vec::with_capacity(self.faces.len());
        for (outer, holes) in self.faces.iter().zip(&self.holes) {
            let mut rings = Vec::with_capacity(1 + holes.len());
            for r in std::iter::once(outer).chain(holes) {
                let ids: Vec<u32> = r
                    .iter()
                    .map(|&i| {
                        if order[i as usize] == u32::MAX {
                            order[i as usize] = verts.len() as u32;
                            let p = self.points[i as usize];
                            verts.push([q(p.x), q(p.y), q(p.z)]);
                        }
                        order[i as usize]
                    })
                    .collect();
                rings.push(ids);
            }
            boundaries.push(rings);
        }
        let mut objects = serde_json::Map::new();
        objects.insert(
            self.name.clone(),
            serde_json::json!({
                "type": "Building",
                "geometry": [{"type": "MultiSurface", "lod": "3", "boundaries": boundaries}],
            }),
        );
        let title =
            format!("proxybuild generated shell {}: Z up, metres; labels in {}.labels.json", self.name, self.name);
        let doc = serde_json::json!({
            "type": "CityJSON",
            "version": "2.0",
            "transform": {"scale": [1e-6, 1e-6, 1e-6], "translate": [0.0, 0.0, 0.0]},
            "metadata": {"title": title},
            "CityObjects": objects,
            "vertices": verts,
        });
        let edges = self
            .labels
            .edges
            .iter()
            .filter_map(|e| {
                let (a, b) = (order[e.v[0] as usize], order[e.v[1] as usize]);
                (a != u32::MAX && b != u32::MAX).then(|| EdgeLabel { v: [a.min(b), a.max(b)], role: e.role })
            })
            .collect();
        (format!("{doc}\n"), Labels { faces: self.labels.faces.clone(), edges })
    }

    /// Write `DIR/NAME.obj` (or `DIR/NAME.city.json` when a face has holes) and
    /// `DIR/NAME.labels.json`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let (text, labels) =
            if self.has_holes() { self.cityjson_text() } else { (self.obj_text(), self.labels.clone()) };
        crate::io::write_atomic(&dir.join(self.file_name()), text.as_bytes())?;
        let json = serde_json::to_string(&labels).map_err(std::io::Error::other)?;
        crate::io::write_atomic(&dir.join(format!("{}.labels.json", self.name)), format!("{json}\n").as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tjunctions_split_and_edges_labelled() {
        let mut b = Builder::default();
        let v = |x: f64, z: f64| DVec3::new(x, 0.0, z);
        // A wall 0..2 × 0..1 and two windows above whose shared corner sits on its top edge.
        b.face(&[v(0.0, 0.0), v(2.0, 0.0), v(2.0, 1.0), v(0.0, 1.0)], "empty_wall");
        b.face(&[v(0.0, 1.0), v(1.0, 1.0), v(1.0, 2.0), v(0.0, 2.0)], "window");
        b.face(&[v(1.0, 1.0), v(2.0, 1.0), v(2.0, 2.0), v(1.0, 2.0)], "window");
        b.label(v(0.0, 1.0), v(2.0, 1.0), "beam");
        b.wire(v(3.0, 0.0), v(3.0, 2.0), "pillar");
        let s = b.finish("t", 1e-4);
        assert_eq!(s.faces[0].len(), 5, "the wall's top edge is split");
        let role = |a: [f64; 2], c: [f64; 2]| {
            let ia = s.points.iter().position(|p| *p == v(a[0], a[1])).unwrap() as u32;
            let ic = s.points.iter().position(|p| *p == v(c[0], c[1])).unwrap() as u32;
            s.labels.edges.iter().find(|e| e.v == [ia.min(ic), ia.max(ic)]).unwrap().role
        };
        assert_eq!(role([0.0, 1.0], [1.0, 1.0]), "beam");
        assert_eq!(role([1.0, 1.0], [2.0, 1.0]), "beam");
        assert_eq!(role([0.0, 0.0], [2.0, 0.0]), "null");
        assert_eq!(role([3.0, 0.0], [3.0, 2.0]), "pillar");
        assert_eq!(s.wires.len(), 1);
        assert!(s.obj_text().contains("\nl "));
    }

    #[test]
    fn a_wall_with_a_window_in_its_hole_is_written_as_cityjson_and_reads_back() {
        let mut b = Builder::default();
        let v = |x: f64, z: f64| DVec3::new(x, 0.0, z);
        let hole = vec![v(1.0, 1.0), v(1.0, 2.0), v(2.0, 2.0), v(2.0, 1.0)];
        b.face_with_holes(
            &[v(0.0, 0.0), v(3.0, 0.0), v(3.0, 3.0), v(0.0, 3.0)],
            std::slice::from_ref(&hole),
            "empty_wall",
        );
        b.face(&hole.iter().rev().copied().collect::<Vec<_>>(), "window");
        b.label(v(1.0, 1.0), v(2.0, 1.0), "beam");
        let s = b.finish("w", 1e-4);
        assert!(s.has_holes());
        assert_eq!(s.file_name(), "w.city.json");
        let (_, labels) = s.cityjson_text();
        let shell = s.read_back().expect("reads back");
        assert_eq!(shell.faces.len(), 2);
        assert_eq!(shell.faces[0].rings.len(), 2, "the wall keeps its hole");
        // The window shares the hole's four edges: 8 edges in all.
        assert_eq!(shell.edges.len(), 8);
        let json = serde_json::to_string(&labels).unwrap();
        let back: LabelsIn = serde_json::from_str(&json).unwrap();
        let (faces, edges) = back.for_shell(&shell).unwrap();
        assert_eq!(faces, ["empty_wall", "window"]);
        assert_eq!(edges.iter().filter(|e| *e == "beam").count(), 1);
        // Without holes the same shell is an OBJ.
        let mut b = Builder::default();
        b.face(&[v(0.0, 0.0), v(3.0, 0.0), v(3.0, 3.0), v(0.0, 3.0)], "empty_wall");
        assert_eq!(b.finish("p", 1e-4).file_name(), "p.obj");
    }

    #[test]
    fn numbers_are_short_and_stable() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(-0.0000001), "0");
        assert_eq!(num(2.5), "2.5");
        assert_eq!(num(1.23456789), "1.234568");
    }
}

//! Component meshes and the procedural generators of the shipped library, in the paper's spirit
//! of Geometry-Nodes components: windows, doors and arches, pillars, swept beams and pipes,
//! railing units. Each builds a [`Mesh`] in its own frame (metres, f32): triangles per material
//! plus the oriented boxes of its parts, which placement tests for collisions.
//!
//! Frames: face components have x across the slot (u), y up it (v), z out of the face (n), and
//! occupy `[-w/2, w/2] × [0, h]` with z ≤ a few centimetres; pillars stand on the origin along +y;
//! swept members run along +x from 0 to their length with their back against the surface at z = 0.

use std::collections::BTreeMap;

use glam::{Quat, Vec2, Vec3};

use crate::library::Asset;
use crate::num::Clamp;
use crate::params::ParamValue;

/// The most repeated parts (brackets, balusters, louvres) one generator draws along a member:
/// a size from a runaway shell cannot make a loop without end.
const MAX_REPEATS: usize = 20_000;

/// How much of a component the generators draw (`detail low | medium | high` in a recipe,
/// `--detail` for `build` and `batch`). `medium` is what every level builds on: frames, panes,
/// mullions, sills, bases and capitals. `low` keeps the silhouette and the materials (frame and
/// pane, shaft, rail and infill panel) for city tiles; `high` adds what a close view shows:
/// stop beads, lintels or voussoirs with a keystone, sill horns, tracery in pointed heads,
/// panelled door leaves, louvred shutters, moulded bases and capitals by order, turned
/// balusters, pegged beam joints, rounder pipes and shafts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Detail {
    Low,
    #[default]
    Medium,
    High,
}

impl Detail {
    pub const ALL: [Detail; 3] = [Detail::Low, Detail::Medium, Detail::High];

    pub fn name(self) -> &'static str {
        match self {
            Detail::Low => "low",
            Detail::Medium => "medium",
            Detail::High => "high",
        }
    }

    pub fn parse(s: &str) -> Option<Detail> {
        Detail::ALL.into_iter().find(|d| d.name() == s)
    }

    /// Sides of a round section (a column's shaft, a pipe) of the medium level's `n`.
    fn sides(self, n: usize) -> usize {
        match self {
            Detail::Low => (n / 2).max(6),
            Detail::Medium => n,
            Detail::High => n * 3 / 2,
        }
    }
}

impl std::fmt::Display for Detail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An oriented box: centre, half extents, rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    pub centre: Vec3,
    pub half: Vec3,
    pub rot: Quat,
}

impl Obb {
    pub fn transformed(&self, rot: Quat, t: Vec3) -> Obb {
        Obb { centre: rot * self.centre + t, half: self.half, rot: rot * self.rot }
    }
    pub fn corners(&self) -> [Vec3; 8] {
        let mut out = [Vec3::ZERO; 8];
        for (i, c) in out.iter_mut().enumerate() {
            let s = Vec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            *c = self.centre + self.rot * (self.half * s);
        }
        out
    }
}

/// Triangles per material, and the boxes of the parts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub tris: BTreeMap<String, Vec<[Vec3; 3]>>,
    pub boxes: Vec<Obb>,
}

impl Mesh {
    /// Paints the mesh `colour` (a colour parameter's value): every material not yet tinted and
    /// not `keep` (glass, the wall's own reveals) takes the tint; `none` leaves it as it is.
    pub fn tint(&mut self, colour: &str, keep: impl Fn(&str) -> bool) {
        if crate::colour::parse_hex(colour).is_none() {
            return;
        }
        let names: Vec<String> =
            self.tris.keys().filter(|m| !m.contains(crate::colour::TINT_MARK) && !keep(m)).cloned().collect();
        for m in names {
            if let Some(t) = self.tris.remove(&m) {
                self.tris.entry(crate::colour::tinted(&m, colour)).or_default().extend(t);
            }
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.values().map(Vec::len).sum()
    }

    pub fn tri(&mut self, mat: &str, t: [Vec3; 3]) {
        if (t[1] - t[0]).cross(t[2] - t[0]).length_squared() > 1e-14 {
            self.tris.entry(mat.to_string()).or_default().push(t);
        }
    }

    pub fn quad(&mut self, mat: &str, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
        self.tri(mat, [a, b, c]);
        self.tri(mat, [a, c, d]);
    }

    /// An oriented box (also recorded as a part box).
    pub fn cuboid(&mut self, mat: &str, centre: Vec3, half: Vec3, rot: Quat) {
        if half.min_element() <= 0.0 {
            return;
        }
        let o = Obb { centre, half, rot };
        let c = o.corners();
        // Faces as corner indices, counter-clockwise seen from outside.
        for f in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
            self.quad(mat, c[f[0]], c[f[1]], c[f[2]], c[f[3]]);
        }
        self.boxes.push(o);
    }

    pub fn aabox(&mut self, mat: &str, lo: Vec3, hi: Vec3) {
        self.cuboid(mat, (lo + hi) * 0.5, (hi - lo) * 0.5, Quat::IDENTITY);
    }

    /// A prism: an outline (counter-clockwise in x, y) with holes, extruded from z0 to z1.
    pub fn prism(&mut self, mat: &str, outline: &[Vec2], holes: &[Vec<Vec2>], z0: f32, z1: f32) {
        if outline.len() < 3 || z1 <= z0 {
            return;
        }
        let rings: Vec<Vec<glam::DVec3>> = std::iter::once(outline)
            .chain(holes.iter().map(Vec::as_slice))
            .map(|r| r.iter().map(|p| glam::DVec3::new(p.x as f64, p.y as f64, 0.0)).collect())
            .collect();
        let flat: Vec<Vec2> =
            std::iter::once(outline).chain(holes.iter().map(Vec::as_slice)).flatten().copied().collect();
        for t in crate::geom::triangulate(&rings, glam::DVec3::Z) {
            let p = |i: usize, z: f32| flat[i].extend(z);
            self.tri(mat, [p(t[0], z1), p(t[1], z1), p(t[2], z1)]);
            self.tri(mat, [p(t[0], z0), p(t[2], z0), p(t[1], z0)]);
        }
        for ring in std::iter::once(outline).chain(holes.iter().map(Vec::as_slice)) {
            for i in 0..ring.len() {
                let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
                self.quad(mat, a.extend(z0), b.extend(z0), b.extend(z1), a.extend(z1));
            }
        }
        let (lo, hi) = bounds2(outline);
        self.boxes.push(Obb {
            centre: ((lo + hi) * 0.5).extend((z0 + z1) * 0.5),
            half: ((hi - lo) * 0.5).extend((z1 - z0) * 0.5),
            rot: Quat::IDENTITY,
        });
    }

    /// A cylinder of radius `r` from `a` to `b`, `n` sides.
    pub fn cylinder(&mut self, mat: &str, a: Vec3, b: Vec3, r: f32, n: usize) {
        let axis = b - a;
        let len = axis.length();
        if len <= 1e-6 || r <= 0.0 {
            return;
        }
        let rot = Quat::from_rotation_arc(Vec3::Y, axis / len);
        let ring = |k: usize, y: f32| {
            let t = std::f32::consts::TAU * k as f32 / n as f32;
            a + rot * Vec3::new(r * t.cos(), y, -r * t.sin())
        };
        for k in 0..n {
            let (p0, p1, q0, q1) = (ring(k, 0.0), ring(k + 1, 0.0), ring(k, len), ring(k + 1, len));
            self.quad(mat, p0, p1, q1, q0);
            self.tri(mat, [a, p1, p0]);
            self.tri(mat, [b, q0, q1]);
        }
        self.boxes.push(Obb { centre: (a + b) * 0.5, half: Vec3::new(r, len * 0.5, r), rot });
    }

    /// Every triangle and box moved by `rot` then `t`.
    pub fn transformed(&self, rot: Quat, t: Vec3) -> Mesh {
        Mesh {
            tris: self
                .tris
                .iter()
                .map(|(m, ts)| (m.clone(), ts.iter().map(|tr| tr.map(|p| rot * p + t)).collect()))
                .collect(),
            boxes: self.boxes.iter().map(|b| b.transformed(rot, t)).collect(),
        }
    }

    pub fn append(&mut self, other: Mesh) {
        for (m, ts) in other.tris {
            self.tris.entry(m).or_default().extend(ts);
        }
        self.boxes.extend(other.boxes);
    }
}

pub fn bounds2(pts: &[Vec2]) -> (Vec2, Vec2) {
    pts.iter().fold((Vec2::splat(f32::MAX), Vec2::splat(f32::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
}

/// The outline of a window or door `w × h` standing on y = y0, centred on x = 0, counter-clockwise:
/// flat, arched (a semicircle, or a segment when the opening is low) or pointed (two arcs of
/// radius w meeting at the apex, flattened when low).
pub fn outline(w: f32, h: f32, y0: f32, head: &str) -> Vec<Vec2> {
    let hw = w / 2.0;
    let n = 12;
    let mut pts = vec![Vec2::new(-hw, y0), Vec2::new(hw, y0)];
    match head {
        "arched" => {
            // Rise of the arch: a semicircle if there is room, else a segmental arch.
            let rise = hw.min(h * 0.5);
            let spring = y0 + h - rise;
            // Circle through (±hw, spring) and (0, spring + rise).
            let r = (hw * hw + rise * rise) / (2.0 * rise);
            let cy = spring + rise - r;
            let a0 = (spring - cy).atan2(hw);
            pts.push(Vec2::new(hw, spring));
            for k in 1..n {
                let t = a0 + (std::f32::consts::PI - 2.0 * a0) * k as f32 / n as f32;
                pts.push(Vec2::new(r * t.cos(), cy + r * t.sin()));
            }
            pts.push(Vec2::new(-hw, spring));
        }
        "pointed" => {
            // Equilateral arch: centres at the opposite jamb, radius w; apex height √3/2 · w.
            let rise = (w * 0.866).min(h * 0.6);
            let spring = y0 + h - rise;
            // Scale the equilateral curve vertically to the available rise.
            let sy = rise / (w * 0.866);
            pts.push(Vec2::new(hw, spring));
            for k in 1..=n / 2 {
                // Right half: centre (−hw, spring), from angle 0 to 60°.
                let t = std::f32::consts::FRAC_PI_3 * k as f32 / (n / 2) as f32;
                pts.push(Vec2::new(-hw + w * t.cos(), spring + sy * w * t.sin()));
            }
            for k in (0..n / 2).rev() {
                let t = std::f32::consts::FRAC_PI_3 * k as f32 / (n / 2) as f32;
                pts.push(Vec2::new(hw - w * t.cos(), spring + sy * w * t.sin()));
            }
            pts.pop();
            pts.push(Vec2::new(-hw, spring));
        }
        _ => {
            pts.push(Vec2::new(hw, y0 + h));
            pts.push(Vec2::new(-hw, y0 + h));
        }
    }
    pts.dedup_by(|a, b| (*a - *b).length() < 1e-5);
    pts
}

/// The height of the outline's top at x (for mullions under an arched head).
fn top_at(outline: &[Vec2], x: f32) -> f32 {
    let mut best = f32::MIN;
    for i in 0..outline.len() {
        let (a, b) = (outline[i], outline[(i + 1) % outline.len()]);
        if (a.x - x) * (b.x - x) <= 0.0 && (a.x - b.x).abs() > 1e-6 {
            let t = (x - a.x) / (b.x - a.x);
            best = best.max(a.y + t * (b.y - a.y));
        }
    }
    best
}

fn text<'a>(theta: &'a BTreeMap<String, ParamValue>, k: &str, or: &'a str) -> &'a str {
    match theta.get(k) {
        Some(ParamValue::Text(s)) => s,
        _ => or,
    }
}

pub fn number(theta: &BTreeMap<String, ParamValue>, k: &str, or: f64) -> f64 {
    crate::params::num(theta.get(k)).unwrap_or(or)
}

/// The recess reveal: the outline's sides from the face (z = 0) back to z = −depth, facing in.
fn reveal(m: &mut Mesh, mat: &str, out: &[Vec2], depth: f32) {
    for i in 0..out.len() {
        let (a, b) = (out[i], out[(i + 1) % out.len()]);
        m.quad(mat, a.extend(0.0), a.extend(-depth), b.extend(-depth), b.extend(0.0));
    }
}

/// A window or door `w × h` (its footprint on the face), recessed by θ's `recess_depth_m`.
/// `wall` is the host wall's material for the reveal. Everything lies inside the footprint; what
/// a high level adds on the wall around it is [`trim`].
#[allow(clippy::too_many_arguments)]
pub fn opening(
    asset: &Asset,
    theta: &BTreeMap<String, ParamValue>,
    w: f32,
    h: f32,
    wall: &str,
    is_door: bool,
    detail: Detail,
) -> Mesh {
    let mut m = Mesh::default();
    let head = text(theta, "head_profile", "flat");
    let recess = number(theta, "recess_depth_m", 0.1) as f32;
    let f = (number(theta, "frame_thickness_m", 0.06) as f32).clamped(0.01, 0.25 * w.min(h));
    let frame_d = 0.07f32.min(asset.size[2] as f32).max(0.03);
    let out = outline(w, h, 0.0, head);
    reveal(&mut m, wall, &out, recess);
    let inner = outline(w - 2.0 * f, h - (if is_door { 1.0 } else { 2.0 }) * f, if is_door { 0.0 } else { f }, head);
    let (z1, z0) = (-recess, -recess - frame_d);
    m.prism(&asset.material("frame"), &out, std::slice::from_ref(&rev(&inner)), z0, z1);
    let (lo, hi) = bounds2(&inner);
    let high = detail == Detail::High;
    if is_door {
        let leaf = text(theta, "leaf", "single");
        let lm = asset.material("leaf");
        // A fanlight above the leaves (medium and high): the head above where it springs, or
        // the top 0.4 m of a flat-headed door over 2.4 m tall, glazed over a transom bar.
        let spring = jamb_height(&inner, hi.x - lo.x);
        let fan_from = match head {
            _ if detail == Detail::Low || leaf == "none" => None,
            "flat" if hi.y - lo.y > 2.4 => Some(hi.y - 0.4),
            "flat" => None,
            _ if hi.y - spring > 0.15 && spring - lo.y > 1.8 => Some(spring),
            _ => None,
        };
        let leaf_outline = match fan_from {
            Some(y) => clip_y(&inner, lo.y, y),
            None => inner.clone(),
        };
        if let Some(y) = fan_from {
            let bar = 0.05f32;
            let fm = asset.material("frame");
            m.aabox(&fm, Vec3::new(lo.x, y, z0 + 0.005), Vec3::new(hi.x, y + bar, z0 + 0.055));
            let light = clip_y(&inner, y + bar, hi.y);
            // A door's asset names no glass of its own: the library's.
            let glass = if asset.materials.contains_key("glass") { asset.material("glass") } else { "glass".into() };
            m.prism(&glass, &light, &[], z0 + 0.025, z0 + 0.035);
            if high && head != "flat" {
                // Radiating glazing bars, a sunburst of five.
                let c = Vec2::new((lo.x + hi.x) / 2.0, y + bar);
                let r = hi.y - c.y;
                for k in 1..6 {
                    let t = std::f32::consts::PI * k as f32 / 6.0;
                    let d = Vec2::new(t.cos(), t.sin());
                    let (a, b) = (c + d * 0.02, c + d * (r - 0.02).max(0.03));
                    let mid = (a + b) / 2.0;
                    let half = Vec3::new((b - a).length() / 2.0, 0.012, 0.015);
                    let rot = Quat::from_rotation_z(t);
                    m.cuboid(&fm, mid.extend(z0 + 0.03), half, rot);
                }
            }
        }
        let mut leaves = Vec::new();
        match leaf {
            "none" => {}
            "double" => {
                let gap = 0.01;
                let half_w = (hi.x - lo.x - gap) / 2.0;
                for (x0, x1) in [(lo.x, lo.x + half_w), (hi.x - half_w, hi.x)] {
                    let piece: Vec<Vec2> = clip_x(&leaf_outline, x0, x1);
                    m.prism(&lm, &piece, &[], z0 + 0.01, z0 + 0.05);
                    leaves.push((x0, x1));
                }
            }
            _ => {
                m.prism(&lm, &leaf_outline, &[], z0 + 0.01, z0 + 0.05);
                leaves.push((lo.x, hi.x));
            }
        }
        if detail == Detail::Low {
            return m;
        }
        if high {
            // Raised panels, two across and three up each leaf, below where the head springs
            // (or the fanlight's transom).
            let top = fan_from.unwrap_or(spring).min(spring.max(lo.y + 0.6)).max(lo.y + 0.6);
            for (x0, x1) in leaves {
                let (mx, my) = (0.08f32, 0.1f32);
                let (pw, ph) = ((x1 - x0 - 3.0 * mx) / 2.0, (top - lo.y - 4.0 * my) / 3.0);
                if pw < 0.08 || ph < 0.1 {
                    continue;
                }
                for c in 0..2 {
                    for r in 0..3 {
                        let (px, py) = (x0 + mx + c as f32 * (pw + mx), lo.y + my + r as f32 * (ph + my));
                        m.aabox(&lm, Vec3::new(px, py, z0 + 0.05), Vec3::new(px + pw, py + ph, z0 + 0.062));
                    }
                }
            }
        }
        // Threshold.
        m.aabox(&asset.material("sill"), Vec3::new(-w / 2.0, 0.0, -recess), Vec3::new(w / 2.0, 0.03, 0.02));
        return m;
    }
    // Glazing, mullions and transoms, sill.
    m.prism(&asset.material("glass"), &inner, &[], z0 + frame_d * 0.45, z0 + frame_d * 0.55);
    if detail == Detail::Low {
        return m;
    }
    let (cols, rows) = match theta.get("mullion_grid") {
        Some(ParamValue::IntList(g)) if g.len() == 2 => (g[0].clamped(1, 8) as usize, g[1].clamped(1, 8) as usize),
        _ => (1, 1),
    };
    let bar: f32 = match asset.kind() {
        "mullioned" => 0.07,
        "lattice" => 0.025,
        "ribbon" | "picture" | "shopfront" => 0.04,
        _ => 0.035,
    };
    let bar = bar.min(f * 0.9);
    let fm = asset.material("frame");
    let (iw, ih) = (hi.x - lo.x, hi.y - lo.y);
    let flat_top = if head == "flat" {
        hi.y
    } else {
        inner
            .iter()
            .filter(|p| (p.x - lo.x).abs() < 1e-4 || (p.x - hi.x).abs() < 1e-4)
            .map(|p| p.y)
            .fold(lo.y, f32::max)
    };
    // Tracery: a pointed head with mullions gets a ring in its head, the mullions stopping where
    // the head springs.
    let tracery = high && head == "pointed" && cols >= 2 && hi.y - flat_top > 0.3;
    for k in 1..cols {
        let x = lo.x + iw * k as f32 / cols as f32;
        let top = if tracery { flat_top } else { top_at(&inner, x).min(hi.y) - 0.002 };
        m.aabox(&fm, Vec3::new(x - bar / 2.0, lo.y, z0 + 0.005), Vec3::new(x + bar / 2.0, top, z1 - 0.005));
    }
    for k in 1..rows {
        let y = lo.y + ih * k as f32 / rows as f32;
        if y + bar / 2.0 < flat_top {
            m.aabox(&fm, Vec3::new(lo.x, y - bar / 2.0, z0 + 0.005), Vec3::new(hi.x, y + bar / 2.0, z1 - 0.005));
        }
    }
    if tracery {
        m.aabox(&fm, Vec3::new(lo.x, flat_top - bar / 2.0, z0 + 0.005), Vec3::new(hi.x, flat_top, z1 - 0.005));
        let rise = hi.y - flat_top;
        let r = (iw * 0.22).min(rise * 0.3);
        let c = Vec2::new(0.0, flat_top + rise * 0.4);
        let ring = |rad: f32| -> Vec<Vec2> {
            (0..16).map(|k| c + Vec2::from_angle(std::f32::consts::TAU * k as f32 / 16.0) * rad).collect()
        };
        if r > bar {
            m.prism(&fm, &ring(r), &[rev(&ring(r - bar * 0.7))], z0 + 0.005, z1 - 0.005);
        }
    }
    if asset.kind() == "sash" && rows < 2 {
        let y = lo.y + ih * 0.5;
        m.aabox(&fm, Vec3::new(lo.x, y - bar, z0 + 0.005), Vec3::new(hi.x, y + bar, z1 - 0.005));
        if high {
            // Sash horns: the upper sash's stiles run on below its meeting rail.
            for x in [lo.x + bar * 0.5, hi.x - bar * 1.5] {
                m.aabox(&fm, Vec3::new(x, y - bar * 3.0, z0 + 0.005), Vec3::new(x + bar, y - bar, z0 + frame_d * 0.45));
            }
        }
    }
    if high {
        // A stop bead: a thin ring stepping the frame's profile in front of the glass.
        let b = (f * 0.3).min(0.02);
        let bead = outline(iw - 2.0 * b, ih - 2.0 * b, lo.y + b, head);
        m.prism(&fm, &inner, &[rev(&bead)], z1 - 0.004, (z1 + 0.012).min(-0.001));
    }
    m.aabox(&asset.material("sill"), Vec3::new(-w / 2.0, 0.0, -recess), Vec3::new(w / 2.0, (0.5 * f).max(0.03), 0.05));
    m
}

/// What a high level adds on the wall around an opening `w × h`: a lintel over a flat head, or
/// voussoirs with a keystone round an arched or pointed one, and under a window the sill's nose
/// and horns. It lies outside the footprint, so it is placed as its own part (and left off where
/// it would collide).
pub fn trim(asset: &Asset, theta: &BTreeMap<String, ParamValue>, w: f32, h: f32, is_door: bool) -> Mesh {
    let mut m = Mesh::default();
    let head = text(theta, "head_profile", "flat");
    let mat = asset.material("sill");
    let out = outline(w, h, 0.0, head);
    let spring = jamb_height(&out, w);
    if head == "flat" || h - spring < 0.05 {
        m.aabox(&mat, Vec3::new(-w / 2.0 - 0.1, h, 0.0), Vec3::new(w / 2.0 + 0.1, h + 0.16, 0.02));
    } else {
        // The head's arc: the outline's points above the jambs, right to left.
        let arc: Vec<Vec2> = out.iter().copied().filter(|p| p.y >= spring - 1e-4).collect();
        let apex = arc.iter().copied().fold(Vec2::new(0.0, f32::MIN), |a, p| if p.y > a.y { p } else { a });
        for pair in arc.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let d = b - a;
            let len = d.length();
            if len < 0.02 {
                continue;
            }
            // Counter-clockwise: the outward normal is on the right of a → b.
            let n = Vec2::new(d.y, -d.x) / len;
            let c = (a + b) * 0.5 + n * 0.09;
            let rot = Quat::from_rotation_z(d.y.atan2(d.x));
            m.cuboid(&mat, c.extend(0.0125), Vec3::new(len / 2.0 - 0.004, 0.09, 0.0125), rot);
        }
        m.aabox(&mat, Vec3::new(apex.x - 0.07, apex.y - 0.02, 0.0), Vec3::new(apex.x + 0.07, apex.y + 0.22, 0.035));
    }
    if !is_door {
        m.aabox(&mat, Vec3::new(-w / 2.0 - 0.06, -0.06, 0.0), Vec3::new(w / 2.0 + 0.06, 0.0, 0.07));
    }
    m
}

/// The height of an outline's straight jambs (where an arched or pointed head springs).
pub fn jamb_height(out: &[Vec2], w: f32) -> f32 {
    out.iter().filter(|p| (p.x.abs() - w / 2.0).abs() < 1e-4).map(|p| p.y).fold(0.0, f32::max)
}

/// A pair of shutters standing open on the wall either side of a window `w` wide with jambs
/// `hj` high: leaves of half the width, 3 cm thick, 5 mm proud of the wall (z = 0).
/// At a high level each leaf is a frame of stiles and rails holding tilted louvres.
pub fn shutters(asset: &Asset, w: f32, hj: f32, detail: Detail) -> Mesh {
    let mut m = Mesh::default();
    let mat = if asset.materials.contains_key("shutter") { asset.material("shutter") } else { asset.material("frame") };
    for (x0, x1) in shutter_spans(w) {
        let s = 0.05f32.min((x1 - x0) * 0.2);
        if detail != Detail::High || hj < 0.4 {
            m.aabox(&mat, Vec3::new(x0, 0.0, 0.005), Vec3::new(x1, hj, 0.035));
            continue;
        }
        m.aabox(&mat, Vec3::new(x0, 0.0, 0.005), Vec3::new(x0 + s, hj, 0.035));
        m.aabox(&mat, Vec3::new(x1 - s, 0.0, 0.005), Vec3::new(x1, hj, 0.035));
        m.aabox(&mat, Vec3::new(x0 + s, 0.0, 0.005), Vec3::new(x1 - s, s, 0.035));
        m.aabox(&mat, Vec3::new(x0 + s, hj - s, 0.005), Vec3::new(x1 - s, hj, 0.035));
        let n = crate::num::count(f64::from((hj - 2.0 * s) / 0.06).floor(), MAX_REPEATS).max(1);
        let pitch = (hj - 2.0 * s) / n as f32;
        for k in 0..n {
            let y = s + (k as f32 + 0.5) * pitch;
            let half = Vec3::new((x1 - x0) / 2.0 - s, pitch * 0.45, 0.004);
            m.cuboid(&mat, Vec3::new((x0 + x1) / 2.0, y, 0.02), half, Quat::from_rotation_x(-0.6));
        }
    }
    m
}

/// The x ranges of the two shutter leaves of a window `w` wide (centred on x = 0).
pub fn shutter_spans(w: f32) -> [(f32, f32); 2] {
    let gap = 0.01;
    [(-w - gap, -w / 2.0 - gap), (w / 2.0 + gap, w + gap)]
}

fn rev(r: &[Vec2]) -> Vec<Vec2> {
    r.iter().rev().copied().collect()
}

/// The part of a convex-ish outline between heights y0 and y1 (a door's leaf below its fanlight,
/// the fanlight above): [`clip_x`] with the axes swapped.
fn clip_y(poly: &[Vec2], y0: f32, y1: f32) -> Vec<Vec2> {
    let swap = |v: Vec2| Vec2::new(v.y, v.x);
    clip_x(&poly.iter().copied().map(swap).collect::<Vec<_>>(), y0, y1).into_iter().map(swap).collect()
}

/// The part of a convex-ish outline between x0 and x1 (for the leaves of a double door).
fn clip_x(poly: &[Vec2], x0: f32, x1: f32) -> Vec<Vec2> {
    let clip = |pts: Vec<Vec2>, keep: &dyn Fn(Vec2) -> f32| -> Vec<Vec2> {
        let mut out = Vec::new();
        for i in 0..pts.len() {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            let (da, db) = (keep(a), keep(b));
            if da >= 0.0 {
                out.push(a);
            }
            if (da >= 0.0) != (db >= 0.0) {
                out.push(a + (b - a) * (da / (da - db)));
            }
        }
        out
    };
    let p = clip(poly.to_vec(), &|p| p.x - x0);
    clip(p, &|p| x1 - p.x)
}

/// A pillar of height `h` standing on the origin: shaft, optional base and capital. Low: the
/// shaft alone; high: a round shaft's base is a plinth under a torus, its capital an echinus
/// under an abacus, an ornate one with volutes.
pub fn pillar(asset: &Asset, theta: &BTreeMap<String, ParamValue>, base: &str, h: f32, detail: Detail) -> Mesh {
    let mut m = Mesh::default();
    let section = text(theta, "cross_section", "square");
    let size = number(theta, "radius_or_width_m", 0.15) as f32;
    // Radius of a circular column, side of a square one.
    let half = if section == "circular" { size } else { size / 2.0 };
    let capital = text(theta, "capital", "none");
    let low = detail == Detail::Low;
    let (base_h, cap_h) = (
        (if base.is_empty() || low { 0.0 } else { 0.15f32 }).min(h * 0.1),
        (if capital == "none" || low { 0.0 } else { 0.15f32 }).min(h * 0.1),
    );
    let shaft = asset.material("shaft");
    let n = detail.sides(16);
    let round = section == "circular";
    if section == "h_section" {
        return steel_column(asset, size / 2.0, base, h, detail);
    }
    match section {
        "circular" => m.cylinder(&shaft, Vec3::new(0.0, base_h, 0.0), Vec3::new(0.0, h - cap_h, 0.0), half, n),
        _ => m.aabox(&shaft, Vec3::new(-half, base_h, -half), Vec3::new(half, h - cap_h, half)),
    }
    let high = detail == Detail::High;
    if base_h > 0.0 {
        let b = half * 1.3;
        let bm = asset.material("base");
        match base {
            "torus" if high && round => {
                m.aabox(&bm, Vec3::new(-b, 0.0, -b), Vec3::new(b, base_h * 0.4, b));
                m.cylinder(&bm, Vec3::new(0.0, base_h * 0.4, 0.0), Vec3::new(0.0, base_h * 0.8, 0.0), half * 1.2, n);
                m.cylinder(&bm, Vec3::new(0.0, base_h * 0.8, 0.0), Vec3::new(0.0, base_h, 0.0), half * 1.08, n);
            }
            "torus" => m.cylinder(&bm, Vec3::ZERO, Vec3::new(0.0, base_h, 0.0), b, n),
            _ => m.aabox(&bm, Vec3::new(-b, 0.0, -b), Vec3::new(b, base_h, b)),
        }
    }
    if cap_h > 0.0 {
        let cm = asset.material("capital");
        let c = half * 1.35;
        let y0 = h - cap_h;
        if high && round {
            // Necking, echinus, abacus.
            m.cylinder(&cm, Vec3::new(0.0, y0, 0.0), Vec3::new(0.0, y0 + cap_h * 0.2, 0.0), half * 1.05, n);
            m.cylinder(
                &cm,
                Vec3::new(0.0, y0 + cap_h * 0.2, 0.0),
                Vec3::new(0.0, y0 + cap_h * 0.6, 0.0),
                half * 1.2,
                n,
            );
            let a = if capital == "ornate" { c * 1.1 } else { c };
            m.aabox(&cm, Vec3::new(-a, y0 + cap_h * 0.6, -a), Vec3::new(a, h, a));
            if capital == "ornate" {
                // Volutes: a scroll each side, rolled about the wall's normal.
                for x in [-a * 0.85, a * 0.85] {
                    let r = cap_h * 0.28;
                    let y = y0 + cap_h * 0.35;
                    m.cylinder(&cm, Vec3::new(x, y, -a * 0.95), Vec3::new(x, y, a * 0.95), r, 12);
                }
            }
        } else if capital == "ornate" {
            m.cylinder(&cm, Vec3::new(0.0, y0, 0.0), Vec3::new(0.0, h - cap_h * 0.45, 0.0), half * 1.15, n);
            m.aabox(&cm, Vec3::new(-c * 1.1, h - cap_h * 0.45, -c * 1.1), Vec3::new(c * 1.1, h, c * 1.1));
        } else {
            m.aabox(&cm, Vec3::new(-c, y0, -c), Vec3::new(c, h, c));
        }
    }
    m
}

/// A rolled steel H column of half width `half`, standing on the origin, its flanges square to
/// z: low, the section alone; medium, on a base plate where the asset has one (`base = "plate"`);
/// high, the plate's four bolts and a cap plate on top.
fn steel_column(asset: &Asset, half: f32, base: &str, h: f32, detail: Detail) -> Mesh {
    let mut m = Mesh::default();
    let shaft = asset.material("shaft");
    let plate = if base == "plate" && detail != Detail::Low { 0.025f32.min(h * 0.05) } else { 0.0 };
    let cap = if detail == Detail::High { 0.02f32.min(h * 0.05) } else { 0.0 };
    let (tf, tw) = ((half * 0.2).max(0.008), (half * 0.12).max(0.006));
    let (y0, y1) = (plate, h - cap);
    for z in [-half, half - tf] {
        m.aabox(&shaft, Vec3::new(-half, y0, z), Vec3::new(half, y1, z + tf));
    }
    m.aabox(&shaft, Vec3::new(-tw / 2.0, y0, -half + tf), Vec3::new(tw / 2.0, y1, half - tf));
    if plate > 0.0 {
        let b = half * 1.6;
        let bm = asset.material("base");
        m.aabox(&bm, Vec3::new(-b, 0.0, -b), Vec3::new(b, plate, b));
        if detail == Detail::High {
            let r = (half * 0.08).clamped(0.006, 0.015);
            for (x, z) in [(-1.0f32, -1.0f32), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
                let c = Vec3::new(x * b * 0.78, plate, z * b * 0.78);
                m.cylinder(&bm, c, c + Vec3::Y * (r * 1.5), r, 6);
            }
        }
    }
    if cap > 0.0 {
        let c = half * 1.1;
        m.aabox(&asset.material("capital"), Vec3::new(-c, h - cap, -c), Vec3::new(c, h, c));
    }
    m
}

/// The cross-section of a swept member: its generator (`pipe` or a beam's), its shape
/// (`rectangular`, `circular`; an `i` asset is I-shaped), `width` (y) × `depth` (z), its back on
/// z = `back`; `up` the world's up in the member's frame (x along it, z out of the wall).
pub struct Section<'a> {
    pub generator: &'a str,
    pub shape: &'a str,
    pub width: f32,
    pub depth: f32,
    pub back: f32,
    pub up: Vec3,
}

/// A member swept along +x from 0 to `len` with the given section. Beams may be rectangular,
/// I-shaped, round, or a classical entablature; pipes are round with wall brackets.
/// Low: no pipe brackets, an entablature one block; medium: a rainwater hopper on an upright
/// pipe's head, a level entablature in its three bands (architrave, frieze, cornice); high:
/// rounder pipes, the architrave's two fasciae and the cornice's bed moulding, and a rectangular
/// beam's joints pegged near both ends.
pub fn sweep(asset: &Asset, sec: &Section, len: f32, detail: Detail) -> Mesh {
    let Section { generator, shape: section, width, depth, back, up } = *sec;
    let mut m = Mesh::default();
    let mat = asset.material("shaft");
    let (hw, zc) = (width / 2.0, back + depth / 2.0);
    if generator == "pipe" || section == "circular" {
        let r = width.min(depth) / 2.0;
        m.cylinder(&mat, Vec3::new(0.0, 0.0, back + r), Vec3::new(len, 0.0, back + r), r, detail.sides(10));
        if generator == "pipe" && back > 0.0 && detail != Detail::Low {
            // Brackets every 2 m, between the wall and the pipe.
            let n = crate::num::count(f64::from(len / 2.0).floor(), MAX_REPEATS);
            for k in 0..=n {
                let x = ((k as f32 + 0.5) * len / (n as f32 + 1.0)).clamped(0.05, len - 0.05);
                m.aabox(&mat, Vec3::new(x - 0.02, -r * 0.6, 0.0), Vec3::new(x + 0.02, r * 0.6, back - 0.001));
            }
            // A hopper head where an upright pipe takes the gutter's water: a box flaring over
            // a short neck, at whichever end is higher.
            if up.x.abs() > 0.9 && len > 1.0 {
                let (hl, nl) = (0.16f32, 0.06f32);
                let at = |t: f32| if up.x > 0.0 { len - t } else { t };
                let (hy, hz) = (r * 2.2 + 0.03, back + r * 2.0 + 0.05);
                let (x0, x1) = (at(hl + nl), at(nl));
                m.aabox(
                    &mat,
                    Vec3::new(x0.min(x1), -r * 1.3, back * 0.5),
                    Vec3::new(x0.max(x1), r * 1.3, back + r * 2.3),
                );
                let (x0, x1) = (at(nl), at(0.0));
                m.aabox(&mat, Vec3::new(x0.min(x1), -hy, back * 0.5), Vec3::new(x0.max(x1), hy, hz));
            }
        }
        return m;
    }
    if asset.kind() == "entablature" && detail != Detail::Low && up.y.abs() > 0.7 {
        // Bands from the foot (t = 0) to the top (t = 1), each as proud as its share of the depth.
        let s = up.y.signum();
        let bands: &[(f32, f32, f32)] = if detail == Detail::High {
            &[(0.0, 0.2, 0.74), (0.2, 0.4, 0.82), (0.4, 0.72, 0.7), (0.72, 0.8, 0.86), (0.8, 1.0, 1.0)]
        } else {
            &[(0.0, 0.4, 0.8), (0.4, 0.72, 0.7), (0.72, 1.0, 1.0)]
        };
        for &(t0, t1, proud) in bands {
            let (y0, y1) = (s * (t0 * width - hw), s * (t1 * width - hw));
            m.aabox(&mat, Vec3::new(0.0, y0.min(y1), back), Vec3::new(len, y0.max(y1), back + depth * proud));
        }
        return m;
    }
    if asset.kind() == "i" {
        let t = (depth * 0.12).max(0.01);
        m.aabox(&mat, Vec3::new(0.0, -hw, back), Vec3::new(len, hw, back + t));
        m.aabox(&mat, Vec3::new(0.0, -hw, back + depth - t), Vec3::new(len, hw, back + depth));
        m.aabox(&mat, Vec3::new(0.0, -t / 2.0, back + t), Vec3::new(len, t / 2.0, back + depth - t));
        return m;
    }
    m.cuboid(&mat, Vec3::new(len / 2.0, 0.0, zc), Vec3::new(len / 2.0, hw, depth / 2.0), Quat::IDENTITY);
    if detail == Detail::High && len > 0.4 {
        let r = (width.min(depth) * 0.12).clamped(0.008, 0.02);
        let front = back + depth;
        for x in [0.1f32.min(len * 0.2), len - 0.1f32.min(len * 0.2)] {
            m.cylinder(&mat, Vec3::new(x, 0.0, front - 0.001), Vec3::new(x, 0.0, front + 0.008), r, 8);
        }
    }
    m
}

/// One railing unit of length `len` along +x, standing on y = 0, with its start post (the run's
/// last post is added by the operator). `infill`: bars, balusters, glass, mesh or solid.
/// Low: bars and balusters become one infill panel; high: balusters are turned (a foot, a
/// bulb, a neck and a cap).
pub fn railing_unit(asset: &Asset, infill: &str, len: f32, height: f32, with_post: bool, detail: Detail) -> Mesh {
    let mut m = Mesh::default();
    let (pm, rm, im) = (asset.material("post"), asset.material("rail"), asset.material("infill"));
    let p = 0.03f32;
    // Posts are centred on the unit boundaries: this unit's start post spans x ∈ [−p, p].
    if with_post {
        m.aabox(&pm, Vec3::new(-p, 0.0, -p), Vec3::new(p, height - 0.05, p));
    }
    let x0 = if with_post { p } else { 0.0 };
    m.aabox(&rm, Vec3::new(0.0, height - 0.05, -p * 1.2), Vec3::new(len, height, p * 1.2));
    let (lo, hi) = (0.08f32, height - 0.05);
    if len - x0 <= 0.02 {
        return m;
    }
    let infill = if detail == Detail::Low && !matches!(infill, "glass" | "solid") { "mesh" } else { infill };
    match infill {
        "glass" | "mesh" | "solid" => {
            let t = if infill == "solid" { p * 1.6 } else { 0.008 };
            m.aabox(&im, Vec3::new(x0 + 0.01, lo, -t), Vec3::new(len - 0.01, hi, t));
        }
        _ => {
            m.aabox(&rm, Vec3::new(x0, lo - 0.04, -p * 0.8), Vec3::new(len, lo, p * 0.8));
            let (gap, s) = if infill == "balusters" { (0.16f32, 0.025f32) } else { (0.12, 0.009) };
            let n = crate::num::count(f64::from((len - x0) / gap).floor(), MAX_REPEATS).max(1);
            let turned = detail == Detail::High && infill == "balusters" && hi - lo > 0.3;
            for k in 0..n {
                let x = x0 + (k as f32 + 0.5) * (len - x0) / n as f32;
                if turned {
                    let y = |t: f32| lo + (hi - lo) * t;
                    m.aabox(&im, Vec3::new(x - s, lo, -s), Vec3::new(x + s, y(0.12), s));
                    m.cylinder(&im, Vec3::new(x, y(0.12), 0.0), Vec3::new(x, y(0.5), 0.0), s * 1.1, 10);
                    m.cylinder(&im, Vec3::new(x, y(0.5), 0.0), Vec3::new(x, y(0.88), 0.0), s * 0.6, 10);
                    m.aabox(&im, Vec3::new(x - s, y(0.88), -s), Vec3::new(x + s, hi, s));
                } else {
                    m.aabox(&im, Vec3::new(x - s, lo, -s), Vec3::new(x + s, hi, s));
                }
            }
        }
    }
    m
}

/// A user's mesh scaled from its own box into `size` (x, y, z), standing on y = 0, centred in x
/// and with its front at z = 0 (face components) — the frame every generator uses.
pub fn fitted(mesh: &Mesh, size: Vec3, front: bool) -> Mesh {
    let pts: Vec<Vec3> = mesh.tris.values().flatten().flatten().copied().collect();
    let (lo, hi) = pts.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
    let ext = (hi - lo).max(Vec3::splat(1e-6));
    let s = size / ext;
    let anchor = Vec3::new((lo.x + hi.x) / 2.0, lo.y, if front { hi.z } else { (lo.z + hi.z) / 2.0 });
    let map = |p: Vec3| (p - anchor) * s;
    let mut out = Mesh::default();
    for (m, ts) in &mesh.tris {
        for t in ts {
            out.tri(m, t.map(map));
        }
    }
    let (a, b) = (map(lo), map(hi));
    out.boxes.push(Obb { centre: (a + b) * 0.5, half: ((b - a) * 0.5).abs(), rot: Quat::IDENTITY });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(poly: &[Vec2]) -> f32 {
        (0..poly.len()).map(|i| poly[i].perp_dot(poly[(i + 1) % poly.len()])).sum::<f32>() / 2.0
    }

    #[test]
    fn outlines_stay_in_their_box_and_turn_left() {
        for head in ["flat", "arched", "pointed"] {
            for (w, h) in [(1.2f32, 1.5f32), (2.0, 0.8), (0.6, 3.0)] {
                let o = outline(w, h, 0.0, head);
                let (lo, hi) = bounds2(&o);
                assert!(
                    lo.x >= -w / 2.0 - 1e-5 && hi.x <= w / 2.0 + 1e-5 && lo.y >= -1e-5 && hi.y <= h + 1e-4,
                    "{head} {w}x{h}: {lo} {hi}"
                );
                assert!((hi.y - h).abs() < 1e-3, "{head} {w}x{h} reaches the top: {}", hi.y);
                let a = area(&o);
                assert!(a > 0.0 && a <= w * h + 1e-4, "{head}: {a}");
                if head != "flat" {
                    assert!(a < w * h * 0.99, "{head} is not a rectangle");
                }
            }
        }
    }

    #[test]
    fn a_cuboid_is_closed_and_outward() {
        let mut m = Mesh::default();
        m.aabox("x", Vec3::ZERO, Vec3::ONE);
        let tris = &m.tris["x"];
        assert_eq!(tris.len(), 12);
        // Signed volume by the divergence theorem: 1 when every face points out.
        let vol: f32 = tris.iter().map(|t| t[0].dot(t[1].cross(t[2])) / 6.0).sum();
        assert!((vol - 1.0).abs() < 1e-5, "{vol}");
    }

    fn theta(pairs: &[(&str, ParamValue)]) -> BTreeMap<String, ParamValue> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
    }

    fn bounds3(m: &Mesh) -> (Vec3, Vec3) {
        m.tris
            .values()
            .flatten()
            .flatten()
            .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)))
    }

    /// Every generator draws more at each level, and the levels keep what the placement tested:
    /// an opening stays inside its footprint and behind the wall at every level, and the trim a
    /// high level adds lies on the wall in front of it, round the footprint.
    /// A door with an arched or pointed head springing above 1.8 m, or a flat one over 2.4 m
    /// tall, gets a glazed fanlight above its leaves at medium and high (none at low), inside its
    /// footprint; a plain door of 2.1 m, or a pointed one whose leaves need its head, has none.
    #[test]
    fn doors_get_fanlights_in_their_heads() {
        let lib = shipped();
        let a = lib.assets.iter().find(|a| a.id == "door_panel_classical").unwrap();
        assert!(!a.materials.contains_key("glass"), "the door names no glass: the library's is used");
        let glazed = |head: &str, h: f32, d: Detail| {
            let m = opening(a, &theta(&[("head_profile", ParamValue::Text(head.into()))]), 1.1, h, "wall", true, d);
            let (lo, hi) = bounds3(&m);
            assert!(lo.y >= -1e-4 && hi.y <= h + 1e-4, "{head} {h} at {d}: inside the footprint");
            m.tris.get("glass").map_or(0, Vec::len)
        };
        for d in [Detail::Medium, Detail::High] {
            assert!(glazed("arched", 2.6, d) > 0, "arched at {d}");
            assert!(glazed("pointed", 3.0, d) > 0, "pointed at {d}");
            assert_eq!(glazed("pointed", 2.4, d), 0, "a pointed door too low to give its head to glass at {d}");
            assert!(glazed("flat", 2.8, d) > 0, "a tall flat door at {d}");
            assert_eq!(glazed("flat", 2.1, d), 0, "a plain door at {d}");
        }
        assert_eq!(glazed("arched", 2.6, Detail::Low), 0);
        assert!(glazed("arched", 2.6, Detail::High) >= glazed("arched", 2.6, Detail::Medium));
    }

    /// The most `of` gives over the mesh's vertices that `keep` keeps (0 when none).
    fn most(m: &Mesh, keep: impl Fn(&Vec3) -> bool, of: impl Fn(&Vec3) -> f32) -> f32 {
        m.tris.values().flatten().flatten().filter(|p| keep(p)).map(of).fold(0.0, f32::max)
    }

    fn shipped() -> crate::library::Library {
        let roles = crate::roles::RoleTable::shipped();
        let params = crate::params::ParamTable::shipped();
        crate::library::Library::shipped(&roles, &params).expect("the shipped library")
    }

    #[test]
    fn an_upright_pipe_has_its_hopper_at_its_head_and_an_entablature_steps_out_upwards() {
        let lib = shipped();
        let asset = |id: &str| lib.assets.iter().find(|a| a.id == id).unwrap_or_else(|| panic!("{id}"));
        // The widest point across the pipe (|y|) near each end of a 4 m pipe.
        let ends = |up: Vec3| {
            let sec = Section { generator: "pipe", shape: "circular", width: 0.1, depth: 0.1, back: 0.03, up };
            let m = sweep(asset("pipe_zinc"), &sec, 4.0, Detail::Medium);
            let wide = |near: f32| most(&m, |p| (p.x - near).abs() < 0.3, |p| p.y.abs());
            (wide(0.0), wide(4.0))
        };
        let (foot, head) = ends(Vec3::X);
        assert!(head > 2.0 * foot, "the hopper at x = len when +x is up: {foot} {head}");
        let (head, foot) = ends(-Vec3::X);
        assert!(head > 2.0 * foot, "at x = 0 when it points down: {head} {foot}");
        let (a, b) = ends(Vec3::ZERO);
        assert!((a - b).abs() < 1e-4, "a level pipe has none: {a} {b}");
        // The cornice (the top band) stands proudest, whichever way the member's y points.
        for s in [1.0f32, -1.0] {
            let sec =
                Section { generator: "beam", shape: "rectangular", width: 0.6, depth: 0.3, back: 0.0, up: Vec3::Y * s };
            let m = sweep(asset("beam_entablature"), &sec, 2.0, Detail::High);
            let proud = |top: bool| most(&m, |p| if top { p.y * s > 0.25 } else { p.y * s < 0.0 }, |p| p.z);
            assert!(proud(true) > proud(false) + 0.02, "up {s}: {} {}", proud(true), proud(false));
        }
    }

    #[test]
    fn each_level_of_detail_draws_more_and_openings_keep_their_footprint() {
        let lib = shipped();
        let asset = |id: &str| lib.assets.iter().find(|a| a.id == id).unwrap_or_else(|| panic!("{id}"));
        let (w, h) = (1.0f32, 2.4f32);
        let lancet = theta(&[
            ("head_profile", ParamValue::Text("pointed".into())),
            ("mullion_grid", ParamValue::IntList(vec![2, 3])),
            ("recess_depth_m", ParamValue::Number(0.15)),
        ]);
        let sash = theta(&[("mullion_grid", ParamValue::IntList(vec![2, 1]))]);
        let door = theta(&[("leaf", ParamValue::Text("double".into()))]);
        let column = theta(&[
            ("cross_section", ParamValue::Text("circular".into())),
            ("capital", ParamValue::Text("ornate".into())),
        ]);
        let mut counts: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for d in Detail::ALL {
            let mut push = |k: &'static str, m: &Mesh| counts.entry(k).or_default().push(m.triangle_count());
            for (k, a, t, is_door) in [
                ("lancet", "win_lancet_gothic", &lancet, false),
                ("sash", "win_sash_georgian", &sash, false),
                ("door", "door_panel_classical", &door, true),
            ] {
                let m = opening(asset(a), t, w, h, "wall", is_door, d);
                let (lo, hi) = bounds3(&m);
                assert!(
                    lo.x >= -w / 2.0 - 1e-4 && hi.x <= w / 2.0 + 1e-4 && lo.y >= -1e-4 && hi.y <= h + 1e-4,
                    "{k} at {d}: {lo} {hi} outside its {w} × {h} footprint"
                );
                assert!(hi.z <= 0.05 + 1e-4, "{k} at {d}: only the sill stands proud, {}", hi.z);
                push(k, &m);
            }
            push("shutters", &shutters(asset("win_sash_georgian"), w, 1.6, d));
            push("column", &pillar(asset("col_corinthian"), &column, "torus", 3.0, d));
            push("balusters", &railing_unit(asset("rail_balusters_stone"), "balusters", 1.6, 1.0, true, d));
            let pipe =
                Section { generator: "pipe", shape: "circular", width: 0.1, depth: 0.1, back: 0.05, up: Vec3::X };
            push("pipe", &sweep(asset("pipe_zinc"), &pipe, 6.0, d));
            let steel = theta(&[("cross_section", ParamValue::Text("h_section".into()))]);
            push("steel column", &pillar(asset("col_steel_h"), &steel, "plate", 3.0, d));
            let band =
                Section { generator: "beam", shape: "rectangular", width: 0.6, depth: 0.3, back: -0.12, up: Vec3::Y };
            push("entablature", &sweep(asset("beam_entablature"), &band, 3.0, d));
        }
        for (k, n) in &counts {
            match *k {
                // A shutter's leaves and a pipe have nothing to leave off at low.
                "shutters" => assert!(n[0] == n[1] && n[1] < n[2], "{k}: {n:?}"),
                _ => assert!(n[0] < n[1] && n[1] < n[2], "{k}: triangles by level {n:?}"),
            }
        }
        let t = trim(asset("win_lancet_gothic"), &lancet, w, h, false);
        let (lo, hi) = bounds3(&t);
        assert!(lo.z >= -1e-4 && hi.z <= 0.08, "on the wall: {lo} {hi}");
        assert!(hi.y > h + 0.1 && lo.y < 0.0 && lo.x < -w / 2.0, "round the footprint: {lo} {hi}");
        assert!(t.boxes.len() >= 10, "voussoirs, keystone, sill: {}", t.boxes.len());
    }

    /// Issue 40: a downpipe the stop-short tries left 0.066 m long gave its brackets the range
    /// `0.05..=0.016` and panicked (`clamp`), in about 3% of one city's buildings. Every swept
    /// section, at every level, on lengths from nothing to tiny to long, builds a mesh whose
    /// vertices are finite and lie along the member.
    #[test]
    fn a_member_shorter_than_its_brackets_or_of_no_length_still_builds() {
        let lib = shipped();
        let asset = |id: &str| lib.assets.iter().find(|a| a.id == id).unwrap_or_else(|| panic!("{id}"));
        let sections = [
            (
                "pipe_zinc",
                Section { generator: "pipe", shape: "circular", width: 0.1, depth: 0.1, back: 0.05, up: Vec3::X },
            ),
            (
                "pipe_zinc",
                Section { generator: "pipe", shape: "circular", width: 0.1, depth: 0.1, back: 0.05, up: -Vec3::X },
            ),
            (
                "beam_entablature",
                Section { generator: "beam", shape: "rectangular", width: 0.6, depth: 0.3, back: 0.0, up: Vec3::Y },
            ),
        ];
        for (id, sec) in &sections {
            for len in [0.0f32, 1e-4, 0.016, 0.066, 0.099, 0.1, 0.41, 1.05, 300.0] {
                for d in Detail::ALL {
                    let m = sweep(asset(id), sec, len, d);
                    let (lo, hi) = bounds3(&m);
                    assert!(lo.is_finite() && hi.is_finite(), "{id} {len} m at {d}: {lo} {hi}");
                    assert!(lo.x >= -0.3 && hi.x <= len + 0.3, "{id} {len} m at {d}: along the member, {lo} {hi}");
                }
            }
        }
    }
}

//! The procedural building generator: pre-partitioned building shells with exact role labels.
//! Each building is drawn from its own seeded stream (seed, index), so a building does not depend
//! on how many others are generated. Pure: returns [`LabelledShell`]s and what was drawn.

use glam::{DQuat, DVec2, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::facade::{levels, partition, Insert};
use super::labelled::{Builder, LabelledShell};

/// What was drawn for one building (for the card and for tests).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Traits {
    pub footprint: &'static str,
    pub roof: &'static str,
    pub storeys: usize,
    pub storey_height: f64,
    pub facade: &'static str,
    pub extras: Vec<&'static str>,
}

pub const FOOTPRINTS: [&str; 9] = ["rect", "L", "T", "U", "courtyard", "orthogonal", "polygon", "round", "curved"];
pub const ROOFS: [&str; 7] = ["flat", "flat_parapet", "flat_terrace", "shed", "gable", "hip", "mansard"];
pub const FACADES: [&str; 6] = ["windows", "shop", "arcade", "half_timbered", "coarse", "strips"];

/// Generate building `index` of the dataset with `seed`.
pub fn generate(seed: u64, index: usize) -> (LabelledShell, Traits) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
    let name = format!("b{index:05}");
    let g = Gen::draw(&mut rng);
    let mut b = Builder::default();
    g.build(&mut b, &mut rng);
    let traits = g.traits();
    let (lo, hi) = b.bounds();
    let tol = 1e-4 * (hi - lo).length();
    let mut shell = b.finish(&name, tol);
    // Place it: any rotation about Z, anywhere near the origin, optional sub-millimetre jitter.
    let rot = DQuat::from_rotation_z(rng.random_range(0.0..std::f64::consts::TAU));
    let shift = DVec3::new(rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0), rng.random_range(-2.0..5.0));
    let jitter = if rng.random_bool(0.3) { 5e-4 } else { 0.0 };
    for p in &mut shell.points {
        let j = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * jitter;
        *p = rot * *p + shift + j;
    }
    (shell, traits)
}

/// The drawn parameters of one building.
struct Gen {
    footprint: &'static str,
    /// Counter-clockwise outer ring; a courtyard's inner ring (clockwise) in `court`.
    ring: Vec<DVec2>,
    court: Option<Vec<DVec2>>,
    roof: &'static str,
    facade: &'static str,
    storeys: usize,
    storey_h: f64,
    bay_w: f64,
    pitch: f64,
    drain: DVec2,
    win: (f64, f64, f64),
    balcony: bool,
    porch: bool,
    pipes: usize,
    roof_windows: bool,
    /// A stacked upper volume: its plan scale and storeys (flat-roofed, star-shaped plans).
    setback: Option<(f64, usize)>,
    dormers: bool,
    triangulated: bool,
}

fn rect(w: f64, d: f64) -> Vec<DVec2> {
    vec![DVec2::new(-w / 2.0, -d / 2.0), DVec2::new(w / 2.0, -d / 2.0), DVec2::new(w / 2.0, d / 2.0), DVec2::new(-w / 2.0, d / 2.0)]
}

fn pts(v: &[(f64, f64)]) -> Vec<DVec2> {
    v.iter().map(|&(x, y)| DVec2::new(x, y)).collect()
}

impl Gen {
    fn draw(rng: &mut ChaCha8Rng) -> Gen {
        // Rectangles (the only plans with pitched roofs here) are 30%, the other plans share the rest.
        let footprint = if rng.random_bool(0.3) { "rect" } else { FOOTPRINTS[rng.random_range(1..FOOTPRINTS.len())] };
        let w: f64 = rng.random_range(8.0..40.0);
        let d = rng.random_range(6.0f64..w.min(25.0).max(6.5));
        let mut court = None;
        let ring = match footprint {
            "rect" => rect(w, d),
            "L" => {
                let (a, b) = (w * rng.random_range(0.35..0.6), d * rng.random_range(0.35..0.6));
                pts(&[(0.0, 0.0), (w, 0.0), (w, b), (a, b), (a, d + 6.0), (0.0, d + 6.0)])
            }
            "T" => {
                let s = w * rng.random_range(0.25..0.4);
                let x0 = (w - s) / 2.0;
                pts(&[(0.0, 0.0), (w, 0.0), (w, d * 0.5), (x0 + s, d * 0.5), (x0 + s, d + 5.0), (x0, d + 5.0), (x0, d * 0.5), (0.0, d * 0.5)])
            }
            "U" => {
                let a = w * rng.random_range(0.25..0.33);
                let depth = d + rng.random_range(4.0..10.0);
                pts(&[(0.0, 0.0), (w, 0.0), (w, depth), (w - a, depth), (w - a, d * 0.5), (a, d * 0.5), (a, depth), (0.0, depth)])
            }
            "courtyard" => {
                let (w, d) = (w.max(18.0), d.max(16.0));
                let (iw, id) = (w - 2.0 * rng.random_range(6.0..8.0), d - 2.0 * rng.random_range(6.0..7.0));
                court = Some(rect(iw, id).into_iter().rev().collect());
                rect(w, d)
            }
            "orthogonal" => {
                // A rectangle with notched corners.
                let mut v = Vec::new();
                let corners = rect(w, d);
                for (k, c) in corners.iter().enumerate() {
                    let prev = corners[(k + 3) % 4];
                    let next = corners[(k + 1) % 4];
                    if rng.random_bool(0.6) {
                        let (nx, ny) = (rng.random_range(2.0..w / 3.0), rng.random_range(2.0..d / 3.0));
                        let to_prev = (prev - *c).normalize();
                        let to_next = (next - *c).normalize();
                        let (sa, sb) = if k % 2 == 0 { (ny, nx) } else { (nx, ny) };
                        v.push(*c + to_prev * sa);
                        v.push(*c + to_prev * sa + to_next * sb);
                        v.push(*c + to_next * sb);
                    } else {
                        v.push(*c);
                    }
                }
                v
            }
            "polygon" => {
                let n = rng.random_range(5..9);
                let r = w / 2.0;
                let mut angles: Vec<f64> = (0..n).map(|k| (k as f64 + rng.random_range(0.15..0.85)) * std::f64::consts::TAU / n as f64).collect();
                angles.sort_by(f64::total_cmp);
                angles.iter().map(|a| DVec2::new(a.cos(), a.sin()) * r * rng.random_range(0.75..1.0)).collect()
            }
            "round" => {
                let n = rng.random_range(16..41);
                let r = (w / 2.0).min(15.0);
                (0..n).map(|k| DVec2::from_angle(k as f64 * std::f64::consts::TAU / n as f64) * r).collect()
            }
            _ => {
                // "curved": a rectangle whose front bulges out in an arc.
                let mut v = vec![DVec2::new(-w / 2.0, -d / 2.0)];
                let n = rng.random_range(8..17);
                let bulge = rng.random_range(1.5..w / 4.0);
                for k in 1..n {
                    let t = k as f64 / n as f64;
                    v.push(DVec2::new(-w / 2.0 + w * t, -d / 2.0 - bulge * (std::f64::consts::PI * t).sin()));
                }
                v.extend([DVec2::new(w / 2.0, -d / 2.0), DVec2::new(w / 2.0, d / 2.0), DVec2::new(-w / 2.0, d / 2.0)]);
                v
            }
        };
        let pitched_ok = footprint == "rect";
        let roof = if pitched_ok && rng.random_bool(0.7) {
            ["shed", "gable", "gable", "hip", "mansard"][rng.random_range(0..5)]
        } else {
            ["flat", "flat", "flat_parapet", "flat_terrace"][rng.random_range(0..4)]
        };
        let facade = match rng.random_range(0..100) {
            0..45 => "windows",
            45..55 => "shop",
            55..63 => "arcade",
            63..78 => "half_timbered",
            78..92 => "coarse",
            _ => "strips",
        };
        let storeys = if facade == "half_timbered" { rng.random_range(1..5) } else { rng.random_range(1..13) };
        let storey_h: f64 = rng.random_range(2.6..4.5);
        let sill: f64 = rng.random_range(0.7..1.0);
        let win_h = (storey_h - sill - 0.4).min(rng.random_range(1.1..1.9));
        Gen {
            footprint,
            ring,
            court,
            roof,
            facade,
            storeys,
            storey_h,
            bay_w: rng.random_range(2.4..4.5),
            pitch: rng.random_range(8f64..60.0).to_radians(),
            drain: DVec2::from_angle(rng.random_range(0.0..std::f64::consts::TAU)) * rng.random_range(0f64..3.0).to_radians().tan(),
            win: (rng.random_range(0.35..0.7), sill, win_h),
            balcony: storeys > 1 && rng.random_bool(0.3),
            porch: rng.random_bool(0.3),
            pipes: rng.random_range(0..3),
            roof_windows: rng.random_bool(0.35),
            setback: (matches!(footprint, "rect" | "polygon" | "round" | "curved") && !matches!(roof, "shed" | "gable" | "hip" | "mansard") && storeys >= 2 && rng.random_bool(0.35))
                .then(|| (rng.random_range(0.55..0.8), rng.random_range(1..5))),
            dormers: rng.random_bool(0.4),
            triangulated: rng.random_bool(0.08),
        }
    }

    fn traits(&self) -> Traits {
        let mut extras = Vec::new();
        let pitched = matches!(self.roof, "shed" | "gable" | "hip" | "mansard");
        for (on, name) in [
            (self.balcony, "balconies"),
            (self.porch && self.facade != "arcade" && !matches!(self.facade, "coarse" | "strips"), "porch"),
            (self.pipes > 0, "pipes"),
            (self.roof_windows && pitched && !self.dormer_roof(), "roof_windows"),
            (self.dormer_roof(), "dormers"),
            (self.setback.is_some(), "setback"),
            (self.triangulated, "triangulated"),
        ] {
            if on {
                extras.push(name);
            }
        }
        Traits { footprint: self.footprint, roof: self.roof, storeys: self.storeys, storey_height: self.storey_h, facade: self.facade, extras }
    }

    /// Box dormers replace roof windows on steep gable roofs.
    fn dormer_roof(&self) -> bool {
        self.roof == "gable" && self.dormers && self.roof_windows && self.pitch >= 30f64.to_radians()
    }

    fn eave(&self) -> f64 {
        self.storeys as f64 * self.storey_h
    }

    /// Height of the flat roof plane (with its drainage slope) above a plan point.
    fn flat_top(&self, p: DVec2) -> f64 {
        if self.setback.is_some() {
            return self.eave();
        }
        let lowest = self.ring.iter().map(|q| q.dot(self.drain)).fold(f64::INFINITY, f64::min);
        self.eave() + p.dot(self.drain) - lowest
    }

    fn build(&self, b: &mut Builder, rng: &mut ChaCha8Rng) {
        b.triangulate = self.triangulated;
        let h = self.eave();
        let mut rings = vec![self.ring.clone()];
        rings.extend(self.court.clone());
        // Ground: the footprint facing down (courtyards split into four hole-free strips).
        for piece in plan_pieces(&self.ring, self.court.as_deref()) {
            let ring: Vec<DVec3> = piece.iter().rev().map(|p| p.extend(0.0)).collect();
            b.face(&ring, "floor");
        }
        match self.roof {
            "shed" | "gable" | "hip" | "mansard" => self.pitched(b, rng),
            _ => {
                let top = |p: DVec2| self.flat_top(p);
                if let Some((scale, upper)) = self.setback {
                    // The lower roof is a terrace ring around the upper volume, in trapezoids.
                    let inner: Vec<DVec2> = self.ring.iter().map(|p| *p * scale).collect();
                    let n = self.ring.len();
                    for k in 0..n {
                        let (a, c) = (self.ring[k], self.ring[(k + 1) % n]);
                        b.face(&[a.extend(h), c.extend(h), inner[(k + 1) % n].extend(h), inner[k].extend(h)], "flat_roof");
                    }
                    let h2 = h + upper as f64 * self.storey_h;
                    for k in 0..n {
                        let (p, q) = (inner[k], inner[(k + 1) % n]);
                        let len = (q - p).length();
                        self.wall(b, rng, p, q, &[DVec2::new(len, h2), DVec2::new(0.0, h2)], false, h);
                    }
                    b.face(&inner.iter().map(|p| p.extend(h2)).collect::<Vec<_>>(), "flat_roof");
                } else {
                    for piece in plan_pieces(&self.ring, self.court.as_deref()) {
                        let ring: Vec<DVec3> = piece.iter().map(|p| p.extend(top(*p))).collect();
                        b.face(&ring, "flat_roof");
                    }
                }
                for ring in &rings {
                    for k in 0..ring.len() {
                        let (p, q) = (ring[k], ring[(k + 1) % ring.len()]);
                        let profile = vec![DVec2::new((q - p).length(), top(q)), DVec2::new(0.0, top(p))];
                        self.wall(b, rng, p, q, &profile, k == 0, 0.0);
                        let (tp, tq) = (p.extend(top(p)), q.extend(top(q)));
                        match self.roof {
                            "flat_parapet" => {
                                let up = DVec3::Z * 0.9;
                                b.face(&[tp, tq, tq + up, tp + up], "empty_wall");
                                b.label(tp + up, tq + up, "railing");
                            }
                            "flat_terrace" => b.label(tp, tq, "railing"),
                            _ => {}
                        }
                    }
                }
            }
        }
        // Downpipes at some corners of the outer ring.
        for k in 0..self.pipes.min(self.ring.len()) {
            let c = self.ring[(k * self.ring.len()) / self.pipes.max(1) % self.ring.len()];
            let top = if matches!(self.roof, "shed" | "gable" | "hip" | "mansard") { h } else { self.flat_top(c) };
            b.label(c.extend(0.0), c.extend(top), "pipe");
        }
    }

    /// Pitched roofs on a rectangular footprint: walls with their top profiles, then the slopes.
    fn pitched(&self, b: &mut Builder, rng: &mut ChaCha8Rng) {
        let c = &self.ring;
        let h = self.eave();
        let (lx, ly) = ((c[1] - c[0]).length(), (c[3] - c[0]).length());
        let up = |p: DVec2, z: f64| p.extend(z);
        let t = self.pitch.tan();
        match self.roof {
            "gable" => {
                let apex = h + ly / 2.0 * t;
                let (r0, r1) = ((c[3] + c[0]) / 2.0, (c[1] + c[2]) / 2.0);
                self.wall(b, rng, c[0], c[1], &[DVec2::new(lx, h), DVec2::new(0.0, h)], true, 0.0);
                self.wall(b, rng, c[1], c[2], &[DVec2::new(ly, h), DVec2::new(ly / 2.0, apex), DVec2::new(0.0, h)], false, 0.0);
                self.wall(b, rng, c[2], c[3], &[DVec2::new(lx, h), DVec2::new(0.0, h)], false, 0.0);
                self.wall(b, rng, c[3], c[0], &[DVec2::new(ly, h), DVec2::new(ly / 2.0, apex), DVec2::new(0.0, h)], false, 0.0);
                self.slope(b, rng, [up(c[0], h), up(c[1], h), up(r1, apex), up(r0, apex)]);
                self.slope(b, rng, [up(c[2], h), up(c[3], h), up(r0, apex), up(r1, apex)]);
            }
            "shed" => {
                // Sheds stay low: at most 30°.
                let high = h + ly * t.min(30f64.to_radians().tan());
                self.wall(b, rng, c[0], c[1], &[DVec2::new(lx, h), DVec2::new(0.0, h)], true, 0.0);
                self.wall(b, rng, c[1], c[2], &[DVec2::new(ly, high), DVec2::new(0.0, h)], false, 0.0);
                self.wall(b, rng, c[2], c[3], &[DVec2::new(lx, high), DVec2::new(0.0, high)], false, 0.0);
                self.wall(b, rng, c[3], c[0], &[DVec2::new(ly, h), DVec2::new(0.0, high)], false, 0.0);
                self.slope(b, rng, [up(c[0], h), up(c[1], h), up(c[2], high), up(c[3], high)]);
            }
            "mansard" => {
                // Steep lower slopes (60–75°) up to a flat top.
                let steep = self.pitch.max(60f64.to_radians()).min(75f64.to_radians());
                let rise = (self.storey_h * 0.9).clamp(2.4, 3.4);
                let inset = (rise / steep.tan()).min(lx.min(ly) / 2.0 - 1.0).max(0.3);
                let centre = (c[0] + c[2]) / 2.0;
                let inner: Vec<DVec2> = c.iter().map(|p| *p + (centre - *p).signum() * inset).collect();
                let top = h + rise;
                for k in 0..4 {
                    let (p, q) = (c[k], c[(k + 1) % 4]);
                    self.wall(b, rng, p, q, &[DVec2::new((q - p).length(), h), DVec2::new(0.0, h)], k == 0, 0.0);
                }
                for k in 0..4 {
                    self.slope(b, rng, [up(c[k], h), up(c[(k + 1) % 4], h), up(inner[(k + 1) % 4], top), up(inner[k], top)]);
                }
                b.face(&inner.iter().map(|p| up(*p, top)).collect::<Vec<_>>(), "flat_roof");
            }
            _ => {
                // Hip: the ridge runs along the longer side; triangles at the short ends.
                let (c, lx, ly) = if lx >= ly { (c.clone(), lx, ly) } else { (vec![c[1], c[2], c[3], c[0]], ly, lx) };
                let apex = h + ly / 2.0 * t;
                let dir = (c[1] - c[0]) / lx;
                let inset = (ly / 2.0).min(lx / 2.0 - 0.5);
                let (r0, r1) = ((c[3] + c[0]) / 2.0 + dir * inset, (c[1] + c[2]) / 2.0 - dir * inset);
                for k in 0..4 {
                    let (p, q) = (c[k], c[(k + 1) % 4]);
                    self.wall(b, rng, p, q, &[DVec2::new((q - p).length(), h), DVec2::new(0.0, h)], k == 0, 0.0);
                }
                self.slope(b, rng, [up(c[0], h), up(c[1], h), up(r1, apex), up(r0, apex)]);
                b.face(&[up(c[1], h), up(c[2], h), up(r1, apex)], "sloped_roof");
                self.slope(b, rng, [up(c[2], h), up(c[3], h), up(r0, apex), up(r1, apex)]);
                b.face(&[up(c[3], h), up(c[0], h), up(r0, apex)], "sloped_roof");
            }
        }
    }

    /// A roof plane given as a quad (eave edge first); with roof windows it is partitioned.
    fn slope(&self, b: &mut Builder, rng: &mut ChaCha8Rng, q: [DVec3; 4]) {
        let u = q[1] - q[0];
        let len_u = u.length();
        let ud = u / len_u;
        let side = q[3] - q[0];
        let vdir = (side - ud * side.dot(ud)).normalize();
        let to2 = |p: DVec3| DVec2::new((p - q[0]).dot(ud), (p - q[0]).dot(vdir));
        let poly: Vec<DVec2> = q.iter().map(|p| to2(*p)).collect();
        if !self.roof_windows {
            b.face(&q, "sloped_roof");
            return;
        }
        let len_v = poly.iter().map(|p| p.y).fold(0.0, f64::max);
        let avoid: Vec<f64> = poly.iter().map(|p| p.x).collect();
        let us = levels(0.0, len_u, 0.0, len_u / (len_u / 3.5).round().max(1.0), 0.4, &avoid);
        let every = rng.random_range(1..3);
        let dormers = self.dormer_roof();
        // A dormer's front must be ≥ 1.3 m tall: the hole climbs that height up the slope.
        let rise = vdir.z.max(1e-3);
        let hole_h = (1.6 / rise).min(len_v * 0.6);
        let part = partition(&poly, us, vec![0.0, len_v], "sloped_roof", |_, i, _| {
            if i % every != 0 {
                Insert::Blank
            } else if dormers {
                Insert::Hole { width: 0.5, sill: len_v * 0.15, height: hole_h }
            } else {
                Insert::Window { width: 0.4, sill: len_v * 0.3, height: (len_v * 0.35).min(1.4) }
            }
        });
        let at = |c: DVec2| q[0] + ud * c.x + vdir * c.y;
        for p in &part.pieces {
            b.face(&p.ring.iter().map(|c| at(*c)).collect::<Vec<_>>(), p.role);
        }
        // Box dormers: a vertical front with a window, two cheeks and a flat roof close each hole.
        for (_, _, [a, c, bb, d], role) in &part.inserts {
            if *role != "hole" {
                continue;
            }
            let (l0, l1, u0, u1) = (at(DVec2::new(*a, *c)), at(DVec2::new(*bb, *c)), at(DVec2::new(*a, *d)), at(DVec2::new(*bb, *d)));
            let lift = DVec3::Z * (u0.z - l0.z);
            let (f0, f1) = (l0 + lift, l1 + lift);
            let (fw, fh) = ((l1 - l0).length(), lift.z);
            let front = [DVec2::ZERO, DVec2::new(fw, 0.0), DVec2::new(fw, fh), DVec2::new(0.0, fh)];
            let part = partition(&front, vec![0.0, fw], vec![0.0, fh], "empty_wall", |_, _, _| Insert::Window { width: 0.6, sill: 0.25, height: fh - 0.55 });
            for p in part.pieces {
                b.face(&p.ring.iter().map(|c| l0 + ud * c.x + DVec3::Z * c.y).collect::<Vec<_>>(), p.role);
            }
            b.face(&[l0, f0, u0], "empty_wall");
            b.face(&[l1, u1, f1], "empty_wall");
            b.face(&[f0, f1, u1, u0], "flat_roof");
        }
    }

    /// One wall from plan point `p` to `q` (outside on the right), its top given as a profile of
    /// (u, z) points from the far end back to the near end.
    #[allow(clippy::too_many_arguments)]
    fn wall(&self, b: &mut Builder, rng: &mut ChaCha8Rng, p: DVec2, q: DVec2, top: &[DVec2], front: bool, z0: f64) {
        let len = (q - p).length();
        let front = front && z0 == 0.0;
        let dir = ((q - p) / len).extend(0.0);
        let normal = DVec3::new(dir.y, -dir.x, 0.0);
        let at = |c: DVec2| p.extend(0.0) + dir * c.x + DVec3::Z * c.y;
        let mut poly = vec![DVec2::new(0.0, z0), DVec2::new(len, z0)];
        poly.extend_from_slice(top);
        let zmax = poly.iter().map(|c| c.y).fold(0.0, f64::max);
        let coarse = matches!(self.facade, "coarse" | "strips");
        if coarse || len < 1.5 {
            let us = if self.facade == "strips" && len > 6.0 {
                let n = rng.random_range(2..6);
                let mut cuts: Vec<f64> = (1..n).map(|k| len * k as f64 / n as f64 + rng.random_range(-0.3..0.3)).collect();
                cuts.insert(0, 0.0);
                cuts.push(len);
                cuts
            } else {
                vec![0.0, len]
            };
            let part = partition(&poly, us, vec![z0, zmax], "empty_wall", |_, _, _| Insert::Blank);
            for piece in part.pieces {
                b.face(&piece.ring.iter().map(|c| at(*c)).collect::<Vec<_>>(), piece.role);
            }
            return;
        }
        let avoid_u: Vec<f64> = poly.iter().map(|c| c.x).collect();
        let avoid_v: Vec<f64> = poly.iter().map(|c| c.y).collect();
        let n_bays = (len / self.bay_w).round().max(1.0);
        let us = levels(0.0, len, 0.0, len / n_bays, 0.4, &avoid_u);
        let vs = levels(z0, zmax, 0.0, self.storey_h, 0.4, &avoid_v);
        let blank = rng.random_bool(0.12) && !front;
        let door_bay = (us.len() - 1) / 2;
        let (wf, sill, wh) = self.win;
        let balcony_wall = self.balcony && front;
        let h = self.storey_h;
        let facade = self.facade;
        let part = partition(&poly, us, vs, "empty_wall", |j, i, cell| {
            let cw = cell[2] - cell[0];
            if blank {
                return Insert::Blank;
            }
            if j == 0 && z0 == 0.0 {
                if front && facade == "arcade" {
                    return Insert::Arch { pier: 0.3, height: 0.8 * h };
                }
                if front && facade == "shop" && cw > 2.0 {
                    return Insert::Door { width: cw - 0.6, height: 0.75 * h };
                }
                if front && i == door_bay {
                    return Insert::Door { width: 1.1, height: 2.2 };
                }
            } else if j > 0 && balcony_wall && i % 2 == 1 {
                return Insert::Door { width: 0.9, height: 2.2 };
            }
            Insert::Window { width: wf, sill, height: wh }
        });
        let half_timber = facade == "half_timbered";
        for piece in &part.pieces {
            let r = &piece.ring;
            let is_rect = r.len() == 4 && (r[0].y - r[1].y).abs() < 1e-9 && (r[1].x - r[2].x).abs() < 1e-9;
            let (w, ht) = if is_rect { (r[1].x - r[0].x, r[2].y - r[1].y) } else { (0.0, 0.0) };
            if half_timber && piece.storey >= 1 && piece.role == "empty_wall" && is_rect && ht > 1.5 && (0.3..3.0).contains(&w) {
                // A braced panel: two triangles, the diagonal a brace.
                let (a, c) = if (piece.bay + piece.storey) % 2 == 0 { (0, 2) } else { (1, 3) };
                b.face(&[at(r[a]), at(r[(a + 1) % 4]), at(r[c])], "empty_wall");
                b.face(&[at(r[c]), at(r[(c + 1) % 4]), at(r[a])], "empty_wall");
                b.label(at(r[a]), at(r[c]), "diagonal_brace");
            } else {
                b.face(&r.iter().map(|c| at(*c)).collect::<Vec<_>>(), piece.role);
            }
        }
        // Arcades: piers are pillars, the openings' heads beams.
        for (j, _, [a, c, bb, d], role) in &part.inserts {
            if *j == 0 && role == &"opening" && facade == "arcade" && front {
                b.label(at(DVec2::new(*a, *c)), at(DVec2::new(*a, *d)), "pillar");
                b.label(at(DVec2::new(*bb, *c)), at(DVec2::new(*bb, *d)), "pillar");
                b.label(at(DVec2::new(*a, *d)), at(DVec2::new(*bb, *d)), "beam");
            }
        }
        if half_timber {
            for &v in part.vs.iter().skip(1).take(part.vs.len().saturating_sub(2)) {
                b.label(at(DVec2::new(0.0, v)), at(DVec2::new(len, v)), "beam");
            }
            if let (Some(&v1), Some(&vt)) = (part.vs.get(1), part.vs.last()) {
                for &u in &part.us[1..part.us.len() - 1] {
                    b.label(at(DVec2::new(u, v1)), at(DVec2::new(u, vt)), "beam");
                }
            }
        }
        // Balconies: a slab in front of each balcony door, railings on its free edges.
        if balcony_wall {
            for (j, i, _, role) in &part.inserts {
                if *j >= 1 && role == &"opening" {
                    let (u0, u1, z) = (part.us[*i], part.us[*i + 1], part.vs[*j]);
                    let out = normal * 1.2;
                    let (a, c) = (at(DVec2::new(u0, z)), at(DVec2::new(u1, z)));
                    b.face(&[a, a + out, c + out, c], "floor");
                    b.label(a, a + out, "railing");
                    b.label(a + out, c + out, "railing");
                    b.label(c + out, c, "railing");
                }
            }
        }
        // A porch: canopy over the door on two posts, with its floor.
        if self.porch && front && part.vs.len() > 2 && facade != "arcade" {
            let i = door_bay.min(part.us.len() - 2);
            let (u0, u1, z) = (part.us[i], part.us[i + 1], part.vs[1]);
            let out = normal * rng.random_range(1.5..2.5);
            let (a, c) = (at(DVec2::new(u0, 0.0)), at(DVec2::new(u1, 0.0)));
            let (ta, tc) = (at(DVec2::new(u0, z)), at(DVec2::new(u1, z)));
            b.face(&[a, a + out, c + out, c], "floor");
            b.face(&[ta, tc, tc + out, ta + out], "flat_roof");
            b.label(ta + out, tc + out, "beam");
            b.wire(a + out, ta + out, "pillar");
            b.wire(c + out, tc + out, "pillar");
        }
    }
}

/// The plan split into hole-free pieces: the ring itself, or a courtyard ring as four strips.
fn plan_pieces(ring: &[DVec2], court: Option<&[DVec2]>) -> Vec<Vec<DVec2>> {
    let Some(inner) = court else { return vec![ring.to_vec()] };
    // Both are axis-aligned rectangles centred on the origin (see `draw`).
    let (ox, oy) = (ring[1].x, ring[2].y);
    let (ix, iy) = (inner.iter().map(|p| p.x).fold(0.0, f64::max), inner.iter().map(|p| p.y).fold(0.0, f64::max));
    vec![
        pts(&[(-ox, -oy), (ox, -oy), (ox, -iy), (-ox, -iy)]),
        pts(&[(-ox, iy), (ox, iy), (ox, oy), (-ox, oy)]),
        pts(&[(-ox, -iy), (-ix, -iy), (-ix, iy), (-ox, iy)]),
        pts(&[(ix, -iy), (ox, -iy), (ox, iy), (ix, iy)]),
    ]
}

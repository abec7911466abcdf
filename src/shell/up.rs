//! Which axis is up, for files whose format does not say (OBJ): Z (GIS data, proxybuild's own
//! shells) or Y (most modelling-tool and game-engine exports).
//!
//! A building is not symmetric along its up axis: it stands on a flat footprint, and its roof
//! slopes rise to its top. Along a horizontal axis it is (nearly) symmetric: a wall or gable at
//! each end, roof slopes on both sides. For each candidate axis `a` the score adds
//! - the flat asymmetry: faces perpendicular to `a` at its lowest end against those at its
//!   highest, `(low − high) / (low + high)` — a pitched building scores 1 along its up axis, 0
//!   along a horizontal one;
//! - the slope height: where the sloped faces (6°–84° off `a`) sit along `a`, from −1 (all at
//!   the bottom) to 1 (all at the top);
//! - the slope facing: which way the sloped faces look along `a`, their normals turned away from
//!   the shell's centre, from −1 (all down) to 1 (all up: roofs);
//!
//! the slope terms counted when the sloped faces are at least 5% of the area (weighted by how
//! much they face along `a`). A face upright along the other candidate axis is not a slope for
//! `a`: were that axis up, it would be a wall (the walls of a star or round plan are at every
//! angle to a horizontal axis, and would otherwise look like slopes along it). No term uses the file's winding, so double-sided meshes score as
//! single-sided ones. A horizontal axis can score high by chance (a star plan, a shed roof), so
//! the up axis needs a lead.
//! An axis is detected when it scores at least [`CONFIDENT`] and at least [`MARGIN`] more than
//! the other; otherwise Z is assumed (a flat-roofed box is up in any direction it rests on).

use glam::DVec3;
use serde::Serialize;

use super::UpAxis;
use crate::geom;

/// Smallest score of a detected up axis (of 3).
pub const CONFIDENT: f64 = 1.2;
/// Smallest lead of a detected up axis over the other.
pub const MARGIN: f64 = 0.8;
/// A Y score from which a shell kept Z up is said to lean towards Y (the info diagnostic).
pub const LEANS: f64 = 0.6;

/// What the detection found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UpDetection {
    /// The axis used: the detected one, else the format's (`declared`), else Z.
    pub axis: UpAxis,
    /// Whether the shape decided it (else the format's axis, or Z, was assumed).
    pub detected: bool,
    /// Score of Z up and of Y up (file axes), rounded.
    pub score_z: f64,
    pub score_y: f64,
    /// The axis the format says is up (glTF: Y), where it says one; `None` for OBJ.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub declared: Option<UpAxis>,
}

/// As [`detect`], for a format that says which axis is up (glTF: Y) but whose files do not all
/// keep to it: the other axis is used only where the shape decides it (a score of at least
/// [`CONFIDENT`] and a lead of [`MARGIN`]), else the declared one.
pub fn detect_declared(positions: &[DVec3], faces: &[Vec<Vec<u32>>], declared: UpAxis) -> UpDetection {
    let d = detect(positions, faces);
    let (other, s_other, s_declared) = match declared {
        UpAxis::Y => (UpAxis::Z, d.score_z, d.score_y),
        _ => (UpAxis::Y, d.score_y, d.score_z),
    };
    let turned = s_other >= CONFIDENT && s_other - s_declared >= MARGIN;
    let kept = s_declared >= CONFIDENT && s_declared - s_other >= MARGIN;
    UpDetection { axis: if turned { other } else { declared }, detected: turned || kept, declared: Some(declared), ..d }
}

/// Decide the up axis of faces given in the file's axes (see the module docs).
pub fn detect(positions: &[DVec3], faces: &[Vec<Vec<u32>>]) -> UpDetection {
    // Per face: unit normal, area, centroid.
    let props: Vec<(DVec3, f64, DVec3)> = faces
        .iter()
        .filter_map(|rings| {
            let pts: Vec<Vec<DVec3>> =
                rings.iter().map(|r| r.iter().filter_map(|&i| positions.get(i as usize).copied()).collect()).collect();
            geom::polygon_props(&pts).filter(|(_, a, _)| a.is_finite() && *a > 0.0)
        })
        .collect();
    let score_z = score(&props, DVec3::Z, DVec3::Y);
    let score_y = score(&props, DVec3::Y, DVec3::Z);
    let (axis, detected) = if score_y >= CONFIDENT && score_y - score_z >= MARGIN {
        (UpAxis::Y, true)
    } else {
        (UpAxis::Z, score_z >= CONFIDENT && score_z - score_y >= MARGIN)
    };
    UpDetection { axis, detected, score_z: geom::round6(score_z), score_y: geom::round6(score_y), declared: None }
}

/// The score of `a` as the up axis against `b` (the other candidate).
fn score(props: &[(DVec3, f64, DVec3)], a: DVec3, b: DVec3) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, _, c) in props {
        lo = lo.min(c.dot(a));
        hi = hi.max(c.dot(a));
    }
    let span = hi - lo;
    if span.is_nan() || span <= 0.0 {
        return 0.0;
    }
    let eps = 0.02 * span;
    // The shell's area-weighted centre, to turn every normal outward (away from it), whatever
    // the file's winding or double-sidedness.
    let (mut wsum, mut centre) = (0.0, DVec3::ZERO);
    for (_, area, c) in props {
        wsum += area;
        centre += *c * *area;
    }
    let centre = centre / wsum.max(f64::MIN_POSITIVE);
    let flat_cos = 6f64.to_radians().cos();
    let steep_cos = 84f64.to_radians().cos();
    let wall_sin = 2f64.to_radians().sin();
    let (mut low, mut high, mut total, mut sloped_area) = (0.0, 0.0, 0.0, 0.0);
    let (mut sloped, mut sloped_at, mut sloped_out) = (0.0, 0.0, 0.0);
    for (n, area, c) in props {
        total += area;
        let along = n.dot(a).abs();
        let t = (c.dot(a) - lo) / span;
        if along >= flat_cos {
            if t * span <= eps {
                low += area;
            } else if (1.0 - t) * span <= eps {
                high += area;
            }
        } else if along >= steep_cos && n.dot(b).abs() >= wall_sin {
            sloped_area += area;
            sloped += area * along;
            sloped_at += area * along * (2.0 * t - 1.0);
            let out = if (*c - centre).dot(*n) >= 0.0 { *n } else { -*n };
            sloped_out += area * out.dot(a);
        }
    }
    let flat = if low + high > 0.0 { (low - high) / (low + high) } else { 0.0 };
    let (slope, outward) =
        if sloped_area >= 0.05 * total { (sloped_at / sloped, sloped_out / sloped) } else { (0.0, 0.0) };
    flat + slope + outward
}

/// Turn Y-up file coordinates into proxybuild's Z up: (x, y, z) → (x, −z, y), as `up y` does.
pub fn y_to_z(p: DVec3) -> DVec3 {
    DVec3::new(p.x, -p.z, p.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gable house 10 × 6 m, walls 3 m, ridge along X at 5 m: vertices and faces in Z-up axes.
    fn house(double: bool) -> (Vec<DVec3>, Vec<Vec<Vec<u32>>>) {
        let p = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [10.0, 6.0, 0.0],
            [0.0, 6.0, 0.0],
            [0.0, 0.0, 3.0],
            [10.0, 0.0, 3.0],
            [10.0, 6.0, 3.0],
            [0.0, 6.0, 3.0],
            [0.0, 3.0, 5.0],
            [10.0, 3.0, 5.0],
        ];
        let mut f: Vec<Vec<u32>> = vec![
            vec![0, 3, 2, 1],
            vec![0, 1, 5, 4],
            vec![2, 3, 7, 6],
            vec![1, 2, 6, 9, 5],
            vec![3, 0, 4, 8, 7],
            vec![4, 5, 9, 8],
            vec![6, 7, 8, 9],
        ];
        if double {
            let back: Vec<Vec<u32>> = f.iter().map(|r| r.iter().rev().copied().collect()).collect();
            f.extend(back);
        }
        (p.iter().map(|v| DVec3::from(*v)).collect(), f.into_iter().map(|r| vec![r]).collect())
    }

    fn to_y_up(p: &[DVec3]) -> Vec<DVec3> {
        // The inverse of y_to_z: (x, y, z) → (x, z, −y).
        p.iter().map(|v| DVec3::new(v.x, v.z, -v.y)).collect()
    }

    #[test]
    fn a_pitched_house_is_found_up_either_way_and_double_sided() {
        for double in [false, true] {
            let (p, f) = house(double);
            let z = detect(&p, &f);
            assert_eq!((z.axis, z.detected), (UpAxis::Z, true), "{z:?}");
            let y = detect(&to_y_up(&p), &f);
            assert_eq!((y.axis, y.detected), (UpAxis::Y, true), "{y:?}");
            assert!(to_y_up(&p).iter().map(|v| y_to_z(*v)).zip(&p).all(|(a, b)| a.distance(*b) < 1e-12));
        }
    }

    #[test]
    fn a_flat_roofed_box_is_assumed_z_up() {
        let (mut p, f) = house(false);
        p[8].z = 3.0;
        p[9].z = 3.0;
        p[8].y = 3.0;
        let d = detect(&p, &f[..5].iter().cloned().chain([vec![vec![4, 5, 6, 7]]]).collect::<Vec<_>>());
        assert_eq!((d.axis, d.detected), (UpAxis::Z, false), "{d:?}");
        let d = detect(&to_y_up(&p), &f[..5].iter().cloned().chain([vec![vec![4, 5, 6, 7]]]).collect::<Vec<_>>());
        assert_eq!(d.axis, UpAxis::Z, "not confident, so Z: {d:?}");
    }
}

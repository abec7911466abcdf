//! Shells as real files deform them, for the soak of the whole build path (`proxybuild bench
//! --fuzz`, `crate::soak`): a generated building's shell fan-triangulated or earcut as modelling
//! tools export it, doubled back to back, scaled 0.01–100× or stretched (1 m sheds, 300 m blocks,
//! 0.3 m and 8 m storeys, walls a few centimetres thick), with faces removed, slivers, duplicate
//! and repeated vertices, collapsed faces and jitter. Each is a pure function of the raw shell and
//! a seeded stream; none promises a sensible building, only a shell a reader could give us.

use glam::DVec3;
use rand::Rng;
use serde::Serialize;

use crate::num::Clamp;
use crate::shell::{FaceSource, RawFace, RawShell};

use super::labelled::LabelledShell;

/// One deformation of a raw shell.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Perturbation {
    /// Every polygon as a fan from its first vertex (wrong for a concave polygon, as careless
    /// exporters are; holes dropped).
    Fan,
    /// Every polygon earcut into triangles with its holes, as careful exporters do.
    Earcut,
    /// Every face twice, the copy reversed (a double-sided export).
    BackToBack,
    /// All coordinates times `factor` about the origin.
    Scale { factor: f64 },
    /// Each axis scaled on its own about the shell's centre: a 1 m shed, a 300 m block, 0.3 m or
    /// 8 m storeys (z), a wall a few centimetres thick (one plan axis).
    Stretch { x: f64, y: f64, z: f64 },
    /// A share of the faces left out.
    DropFaces { share: f64 },
    /// `count` thin triangles along random edges, `width` metres wide.
    Slivers { count: usize, width: f64 },
    /// A share of the ring corners pointed at a copy of their vertex, moved by up to `offset`.
    DuplicateVertices { share: f64, offset: f64 },
    /// A share of the ring corners written twice in a row.
    RepeatedVertices { share: f64 },
    /// `count` faces collapsed to a line or a point.
    CollapsedFaces { count: usize },
    /// Every vertex moved at random by up to `amount` metres (faces no longer planar).
    Jitter { amount: f64 },
}

/// The raw shell a loader would give for a generated shell (outer rings with their holes, wires),
/// before welding and the rest of `build_shell`.
pub fn raw_of(shell: &LabelledShell) -> RawShell {
    let faces = shell
        .faces
        .iter()
        .zip(&shell.holes)
        .enumerate()
        .map(|(i, (outer, holes))| RawFace {
            rings: std::iter::once(outer.clone()).chain(holes.iter().cloned()).collect(),
            source: FaceSource { object: Some(shell.name.clone()), surface: Some(i), ..Default::default() },
        })
        .collect();
    RawShell {
        object: Some(shell.name.clone()),
        positions: shell.points.clone(),
        faces,
        wires: shell.wires.iter().map(|w| w.to_vec()).collect(),
        up: None,
        precision: None,
        attributes: Default::default(),
        provenance: Default::default(),
    }
}

/// Applies `p` to `raw` with the random choices from `rng`.
pub fn apply(raw: &mut RawShell, p: &Perturbation, rng: &mut impl Rng) {
    match *p {
        Perturbation::Fan => triangulate(raw, false),
        Perturbation::Earcut => triangulate(raw, true),
        Perturbation::BackToBack => {
            let copies: Vec<RawFace> = raw
                .faces
                .iter()
                .map(|f| RawFace {
                    rings: f.rings.iter().map(|r| r.iter().rev().copied().collect()).collect(),
                    source: f.source.clone(),
                })
                .collect();
            raw.faces.extend(copies);
        }
        Perturbation::Scale { factor } => raw.positions.iter_mut().for_each(|v| *v *= factor),
        Perturbation::Stretch { x, y, z } => {
            let (lo, hi) = crate::shell::bounds(raw.positions.iter().copied());
            let c = DVec3::new((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0, lo.z);
            raw.positions.iter_mut().for_each(|v| *v = c + (*v - c) * DVec3::new(x, y, z));
        }
        Perturbation::DropFaces { share } => {
            if raw.faces.len() > 1 {
                raw.faces.retain(|_| !rng.random_bool(share.clamped(0.0, 1.0)));
            }
        }
        Perturbation::Slivers { count, width } => slivers(raw, count, width, rng),
        Perturbation::DuplicateVertices { share, offset } => {
            let share = share.clamped(0.0, 1.0);
            let n = raw.positions.len();
            for f in &mut raw.faces {
                for v in f.rings.iter_mut().flatten() {
                    if n > 0 && rng.random_bool(share) {
                        let d = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), 0.0) * offset;
                        raw.positions.push(raw.positions[*v as usize] + d);
                        *v = (raw.positions.len() - 1) as u32;
                    }
                }
            }
        }
        Perturbation::RepeatedVertices { share } => {
            let share = share.clamped(0.0, 1.0);
            for f in &mut raw.faces {
                for r in &mut f.rings {
                    *r = r
                        .iter()
                        .flat_map(|&v| std::iter::repeat_n(v, 1 + usize::from(rng.random_bool(share))))
                        .collect();
                }
            }
        }
        Perturbation::CollapsedFaces { count } => {
            for _ in 0..count {
                if raw.faces.is_empty() {
                    break;
                }
                let k = rng.random_range(0..raw.faces.len());
                let ring = &mut raw.faces[k].rings[0];
                let (a, b) = (ring[0], ring[ring.len() / 2]);
                // To a line (every vertex one of two), or to a point.
                let line = rng.random_bool(0.5);
                for (i, v) in ring.iter_mut().enumerate() {
                    *v = if line && i % 2 == 1 { b } else { a };
                }
            }
        }
        Perturbation::Jitter { amount } => {
            for v in &mut raw.positions {
                *v += DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                    * amount;
            }
        }
    }
}

/// Every face as triangles: earcut with its holes, or a fan of its outer ring.
fn triangulate(raw: &mut RawShell, earcut: bool) {
    let mut out = Vec::with_capacity(raw.faces.len() * 2);
    for f in &raw.faces {
        let Some(outer) = f.rings.first().filter(|r| r.len() >= 3) else { continue };
        let tris: Vec<[u32; 3]> = if earcut {
            let rings: Vec<Vec<DVec3>> =
                f.rings.iter().map(|r| r.iter().map(|&v| raw.positions[v as usize]).collect()).collect();
            let flat: Vec<u32> = f.rings.iter().flatten().copied().collect();
            let normal = crate::geom::ring_area_vector2(&rings[0]).try_normalize().unwrap_or(DVec3::Z);
            crate::geom::triangulate(&rings, normal).into_iter().map(|t| t.map(|i| flat[i])).collect()
        } else {
            (1..outer.len() - 1).map(|i| [outer[0], outer[i], outer[i + 1]]).collect()
        };
        out.extend(tris.into_iter().map(|t| RawFace { rings: vec![t.to_vec()], source: f.source.clone() }));
    }
    raw.faces = out;
}

/// Thin triangles along random face edges, `width` wide, standing out of the face's plane.
fn slivers(raw: &mut RawShell, count: usize, width: f64, rng: &mut impl Rng) {
    for _ in 0..count {
        if raw.faces.is_empty() {
            return;
        }
        let f = &raw.faces[rng.random_range(0..raw.faces.len())];
        let ring = &f.rings[0];
        if ring.len() < 2 {
            continue;
        }
        let k = rng.random_range(0..ring.len());
        let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
        let (pa, pb) = (raw.positions[a as usize], raw.positions[b as usize]);
        let side = (pb - pa).cross(DVec3::Z).try_normalize().unwrap_or(DVec3::X);
        raw.positions.push(pa.lerp(pb, 0.5) + side * width);
        let c = (raw.positions.len() - 1) as u32;
        let source = f.source.clone();
        raw.faces.push(RawFace { rings: vec![vec![a, b, c]], source });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn house() -> RawShell {
        raw_of(&crate::dataset::generator::generate(1, 3).0)
    }

    #[test]
    fn the_raw_shell_builds_as_the_generated_one_reads_back() {
        let labelled = crate::dataset::generator::generate(1, 3).0;
        let s = crate::shell::topology::build_shell(raw_of(&labelled), 1e-4).unwrap();
        let back = labelled.read_back().unwrap();
        assert_eq!((s.faces.len(), s.edges.len()), (back.faces.len(), back.edges.len()));
    }

    #[test]
    fn every_perturbation_leaves_indices_in_range_and_shells_that_load_or_are_refused() {
        let all = [
            Perturbation::Fan,
            Perturbation::Earcut,
            Perturbation::BackToBack,
            Perturbation::Scale { factor: 0.01 },
            Perturbation::Stretch { x: 1.0, y: 0.01, z: 2.7 },
            Perturbation::DropFaces { share: 0.3 },
            Perturbation::Slivers { count: 5, width: 0.001 },
            Perturbation::DuplicateVertices { share: 0.2, offset: 1e-7 },
            Perturbation::RepeatedVertices { share: 0.2 },
            Perturbation::CollapsedFaces { count: 3 },
            Perturbation::Jitter { amount: 0.01 },
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for p in &all {
            let mut raw = house();
            let faces = raw.faces.len();
            apply(&mut raw, p, &mut rng);
            let n = raw.positions.len() as u32;
            assert!(raw.faces.iter().flat_map(|f| f.rings.iter().flatten()).all(|&v| v < n), "{p:?}");
            match p {
                Perturbation::BackToBack => assert_eq!(raw.faces.len(), 2 * faces),
                Perturbation::Fan | Perturbation::Earcut => {
                    assert!(raw.faces.iter().all(|f| f.rings.len() == 1 && f.rings[0].len() == 3), "{p:?}")
                }
                _ => {}
            }
            // A shell or a load error, never a panic.
            let _ = crate::shell::topology::build_shell(raw, 1e-4);
        }
    }
}

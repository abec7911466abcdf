//! A generated city tile in the shape 3D BAG publishes: a CityJSONSeq stream of LoD 2.2
//! buildings (a `Building` with its construction year and roof type, and one `BuildingPart`
//! holding a `Solid` whose surfaces are `WallSurface`, `RoofSurface` and `GroundSurface`), one
//! polygon per wall side as 3D BAG's walls are, in EPSG:7415 with a quantising `transform`.
//!
//! It is what `proxybuild bench --batch` runs when no tile is given, and what the memory and
//! throughput tests stream: 30% sheds and garages, 55% row and detached houses of two or three
//! storeys, 12% larger buildings, 3% blocks of flats of four to ten storeys; gable, hip, shed and
//! flat roofs; each building rotated and placed on a grid. Seeded: the same `n` and `seed` give
//! the same bytes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

/// The tile's origin (metres, EPSG:7415), a corner of Delft.
const ORIGIN: [f64; 3] = [84_000.0, 446_000.0, 0.0];
const SCALE: f64 = 0.001;
/// Grid spacing of the buildings (m).
const PITCH: f64 = 60.0;

/// The header line of the stream.
pub fn header() -> String {
    let h = json!({
        "type": "CityJSON",
        "version": "2.0",
        "transform": {"scale": [SCALE, SCALE, SCALE], "translate": ORIGIN},
        "metadata": {"referenceSystem": "https://www.opengis.net/def/crs/EPSG/0/7415", "title": "proxybuild generated LoD 2.2 tile"},
        "CityObjects": {},
        "vertices": []
    });
    h.to_string()
}

#[derive(Clone, Copy)]
enum Roof {
    Flat,
    Gable,
    Hip,
    Shed,
}

/// One building as a CityJSONFeature line (no newline).
pub fn feature(i: usize, seed: u64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    // What a Dutch tile holds: sheds and garages, row and detached houses, larger buildings, a
    // few blocks of flats.
    let kind = rng.random_range(0..100);
    let (len, wid, storeys, storey_h) = match kind {
        0..30 => (rng.random_range(2.5..7.0), rng.random_range(2.5..6.0), 1, rng.random_range(2.3..3.0)),
        30..85 => (
            rng.random_range(8.0..12.0),
            rng.random_range(5.0..9.0),
            rng.random_range(2..4),
            rng.random_range(2.6..3.0),
        ),
        85..97 => (
            rng.random_range(12.0..25.0),
            rng.random_range(9.0..15.0),
            rng.random_range(2..5),
            rng.random_range(2.8..3.4),
        ),
        _ => (
            rng.random_range(20.0..60.0),
            rng.random_range(10.0..16.0),
            rng.random_range(4..11),
            rng.random_range(2.8..3.1),
        ),
    };
    let eave = storeys as f64 * storey_h;
    let roof = match (kind, rng.random_range(0..20)) {
        (0..30, 0..14) | (97.., _) | (85..97, 0..8) | (30..85, 0..3) => Roof::Flat,
        (0..30, _) => Roof::Shed,
        (_, 8..11) | (30..85, 3..6) => Roof::Hip,
        (_, 11..13) => Roof::Shed,
        _ => Roof::Gable,
    };
    let rise = match roof {
        Roof::Flat => 0.0,
        Roof::Shed => rng.random_range(0.5..2.0),
        _ => wid * 0.5 * rng.random_range(0.6..1.2),
    };
    let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let cols = 30;
    let centre = [
        (i % cols) as f64 * PITCH + rng.random_range(-5.0..5.0),
        (i / cols) as f64 * PITCH + rng.random_range(-5.0..5.0),
    ];
    let (c, s) = (angle.cos(), angle.sin());
    let mut vertices: Vec<[i64; 3]> = Vec::new();
    let mut at = |x: f64, y: f64, z: f64| -> usize {
        let (wx, wy) = (centre[0] + c * x - s * y, centre[1] + s * x + c * y);
        vertices.push([(wx / SCALE).round() as i64, (wy / SCALE).round() as i64, (z / SCALE).round() as i64]);
        vertices.len() - 1
    };
    let (hl, hw) = (len / 2.0, wid / 2.0);
    let ground = [at(-hl, -hw, 0.0), at(hl, -hw, 0.0), at(hl, hw, 0.0), at(-hl, hw, 0.0)];
    // (ring, semantic index: 0 wall, 1 roof, 2 ground)
    let mut surfaces: Vec<(Vec<usize>, usize)> = vec![(ground.iter().rev().copied().collect(), 2)];
    let top = eave + rise;
    match roof {
        Roof::Flat => {
            let e = [at(-hl, -hw, eave), at(hl, -hw, eave), at(hl, hw, eave), at(-hl, hw, eave)];
            for k in 0..4 {
                surfaces.push((vec![ground[k], ground[(k + 1) % 4], e[(k + 1) % 4], e[k]], 0));
            }
            surfaces.push((e.to_vec(), 1));
        }
        Roof::Gable | Roof::Hip => {
            let e = [at(-hl, -hw, eave), at(hl, -hw, eave), at(hl, hw, eave), at(-hl, hw, eave)];
            let inset = if matches!(roof, Roof::Hip) { hw.min(hl * 0.45) } else { 0.0 };
            let r = [at(-hl + inset, 0.0, top), at(hl - inset, 0.0, top)];
            surfaces.push((vec![ground[0], ground[1], e[1], e[0]], 0));
            surfaces.push((vec![ground[2], ground[3], e[3], e[2]], 0));
            surfaces.push((vec![e[0], e[1], r[1], r[0]], 1));
            surfaces.push((vec![e[2], e[3], r[0], r[1]], 1));
            if inset > 0.0 {
                surfaces.push((vec![ground[1], ground[2], e[2], e[1]], 0));
                surfaces.push((vec![ground[3], ground[0], e[0], e[3]], 0));
                surfaces.push((vec![e[1], e[2], r[1]], 1));
                surfaces.push((vec![e[3], e[0], r[0]], 1));
            } else {
                surfaces.push((vec![ground[1], ground[2], e[2], r[1], e[1]], 0));
                surfaces.push((vec![ground[3], ground[0], e[0], r[0], e[3]], 0));
            }
        }
        Roof::Shed => {
            let e = [at(-hl, -hw, eave), at(hl, -hw, eave), at(hl, hw, top), at(-hl, hw, top)];
            for k in 0..4 {
                surfaces.push((vec![ground[k], ground[(k + 1) % 4], e[(k + 1) % 4], e[k]], 0));
            }
            surfaces.push((e.to_vec(), 1));
        }
    }
    let id = format!("NL.IMBAG.Pand.{:016}", 503_100_000_000_000u64 + i as u64);
    let part = format!("{id}-0");
    let boundaries: Vec<Value> = surfaces.iter().map(|(ring, _)| json!([ring])).collect();
    let values: Vec<usize> = surfaces.iter().map(|(_, k)| *k).collect();
    let year = match rng.random_range(0..10) {
        0..2 => rng.random_range(1850..1930),
        2..6 => rng.random_range(1930..1975),
        _ => rng.random_range(1975..2024),
    };
    let dak = match roof {
        Roof::Flat => "horizontal",
        Roof::Shed => "single horizontal",
        _ => "slanted",
    };
    let f = json!({
        "type": "CityJSONFeature",
        "id": id,
        "CityObjects": {
            id.clone(): {
                "type": "Building",
                "attributes": {
                    "oorspronkelijkbouwjaar": year,
                    "b3_dak_type": dak,
                    "b3_h_dak_max": (top * 100.0).round() / 100.0,
                    "b3_bouwlagen": storeys,
                    "status": "Pand in gebruik"
                },
                "children": [part.clone()]
            },
            part: {
                "type": "BuildingPart",
                "parents": [id],
                "geometry": [{
                    "type": "Solid",
                    "lod": "2.2",
                    "boundaries": [boundaries],
                    "semantics": {
                        "surfaces": [{"type": "WallSurface"}, {"type": "RoofSurface"}, {"type": "GroundSurface"}],
                        "values": [values]
                    }
                }]
            }
        },
        "vertices": vertices
    });
    f.to_string()
}

/// The whole stream of `n` buildings: the header and a feature per line.
pub fn stream(n: usize, seed: u64) -> String {
    let mut out = header();
    out.push('\n');
    for i in 0..n {
        out.push_str(&feature(i, seed));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shell::{self, LoadOptions};

    #[test]
    fn a_tile_reads_back_as_closed_lod22_buildings_with_their_attributes() {
        let text = stream(40, 7);
        assert_eq!(text, stream(40, 7), "seeded");
        let dir = std::env::temp_dir().join(format!("pb-tile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("tile.city.jsonl");
        std::fs::write(&path, &text).unwrap();
        let raws = shell::read_raw(&path, &LoadOptions::default()).unwrap();
        assert_eq!(raws.len(), 40);
        for raw in raws {
            assert!(raw.attributes.contains_key("oorspronkelijkbouwjaar"), "{:?}", raw.object);
            let s = shell::topology::build_shell(raw, 1e-4).unwrap();
            assert!(s.faces.len() >= 6, "a box at least");
            let (lo, hi) = s.bounds();
            let size = hi - lo;
            assert!(size.z > 2.0 && size.x.max(size.y) > 2.0 && size.x.max(size.y) < 70.0);
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}

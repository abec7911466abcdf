//! Procedural PBR textures: a material's pattern (brick bond, ashlar, plaster, timber, roof
//! tiles, …; `texture = "…"` in `assets/materials.toml`) baked to three tileable PNGs, base
//! colour (the material's colour, or the tint asked for, varied brick by brick), tangent-space
//! normal (from a height field: mortar joints and tile edges recessed) and metallic-roughness
//! (glTF's G and B channels). One tile covers `tile_m` metres, so texture coordinates in metres
//! divided by it draw a brick a brick's size on every wall. Pure and deterministic: the noise is
//! a hash of the texel and the pattern, no random state; the same name bakes the same bytes.
//! Baked maps are cached per material for the life of the process and, where the binary asks
//! ([`keep_on_disk`]), in files between processes, so a one-off `build` does not bake them again.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use xxhash_rust::xxh3::xxh3_64;

use crate::library::{Material, Pattern};
use crate::num::Clamp;

/// Texels on a side of every map.
pub const SIZE: usize = 256;

/// The three maps of one material, PNG-encoded (one tile: [`tile_m`] of its pattern).
#[derive(Debug)]
pub struct Baked {
    pub base_color: Vec<u8>,
    pub normal: Vec<u8>,
    pub metallic_roughness: Vec<u8>,
}

/// The metres one tile of `p` covers along the surface (u across, v up or up-slope).
pub fn tile_m(p: Pattern) -> [f64; 2] {
    match p {
        // 4 stretchers of 215 + 10 mm by 8 courses of 65 + 10 mm.
        Pattern::Brick => [0.9, 0.6],
        Pattern::Ashlar => [1.2, 1.2],
        Pattern::Plaster | Pattern::Speckle => [1.0, 1.0],
        Pattern::Timber => [1.2, 0.6],
        Pattern::Concrete => [2.4, 1.2],
        Pattern::RoofTile => [1.2, 1.0],
        Pattern::Slate => [1.0, 0.8],
        Pattern::Shingle => [0.8, 0.6],
        Pattern::MetalSeam => [1.0, 1.0],
        Pattern::Thatch => [0.5, 0.5],
    }
}

/// The folder baked maps are kept in between processes, once the binary sets it.
static DISK: OnceLock<PathBuf> = OnceLock::new();

/// Keep baked maps in `dir` between processes (the binary calls this once, at its start; the
/// library alone keeps them in memory only). A file is named by a hash of what is baked and of
/// this source file, so a change to the patterns bakes anew; one that does not read back whole
/// (a kill mid-write, another version's) is baked again and replaced.
pub fn keep_on_disk(dir: PathBuf) {
    let _ = DISK.set(dir);
}

/// This file's text: part of every disk cache key.
const SOURCE: &str = include_str!("texture.rs");
const MAGIC: &[u8; 8] = b"PBMAPS2\n";

fn disk_path(dir: &Path, key: &str) -> PathBuf {
    // The source's hash once a process, not once a map.
    static SOURCE_HASH: OnceLock<u64> = OnceLock::new();
    let source = *SOURCE_HASH.get_or_init(|| xxh3_64(SOURCE.as_bytes()));
    let h = xxh3_64(format!("{source:016x}|{SIZE}|{key}").as_bytes());
    dir.join(format!("{h:016x}.maps"))
}

/// The file's three maps: the magic, three lengths, a hash of the payload, then the PNGs.
fn kept_bytes(b: &Baked) -> Vec<u8> {
    let payload: Vec<u8> =
        [&b.base_color, &b.normal, &b.metallic_roughness].iter().flat_map(|v| v.iter().copied()).collect();
    let mut out = MAGIC.to_vec();
    for v in [&b.base_color, &b.normal, &b.metallic_roughness] {
        out.extend((v.len() as u32).to_le_bytes());
    }
    out.extend(xxh3_64(&payload).to_le_bytes());
    out.extend(payload);
    out
}

/// [`kept_bytes`] read back; `None` unless it is whole.
fn read_kept(bytes: &[u8]) -> Option<Baked> {
    let rest = bytes.strip_prefix(MAGIC.as_slice())?;
    let n = |i: usize| Some(u32::from_le_bytes(rest.get(4 * i..4 * i + 4)?.try_into().ok()?) as usize);
    let (a, b, c) = (n(0)?, n(1)?, n(2)?);
    let hash = u64::from_le_bytes(rest.get(12..20)?.try_into().ok()?);
    let payload = rest.get(20..)?;
    if payload.len() != a + b + c || xxh3_64(payload) != hash {
        return None;
    }
    Some(Baked {
        base_color: payload[..a].to_vec(),
        normal: payload[a..a + b].to_vec(),
        metallic_roughness: payload[a + b..].to_vec(),
    })
}

/// The maps of `key` baked by `bake_it`, from the disk where they were kept, else baked and
/// kept there (a failure to write is only logged: the maps are still right).
fn through_disk(key: &str, bake_it: impl FnOnce() -> Baked) -> Baked {
    let Some(dir) = DISK.get() else { return bake_it() };
    let path = disk_path(dir, key);
    if let Some(b) = std::fs::read(&path).ok().and_then(|bytes| read_kept(&bytes)) {
        return b;
    }
    let b = bake_it();
    // One writer at a time in this process (the temporary file's name is the process's).
    static WRITE: Mutex<()> = Mutex::new(());
    let _guard = WRITE.lock();
    let written = std::fs::create_dir_all(dir)
        .and_then(|_| crate::io::write_renamed(&path, &kept_bytes(&b), crate::io::Durability::Deferred));
    if let Err(e) = written {
        tracing::debug!("{}: cannot keep the baked maps: {e}", path.display());
    }
    b
}

/// The maps of material `name` (`m` already tinted), baked once per process (and once for all
/// processes with [`keep_on_disk`]).
pub fn baked(name: &str, m: &Material, p: Pattern) -> Arc<Baked> {
    static CACHE: OnceLock<Mutex<BTreeMap<String, Arc<Baked>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    // By what is baked, not the name alone: two asset libraries may define a name differently.
    let key = format!("{name}|{:?}|{}|{}|{p:?}", m.color, m.roughness, m.metallic);
    if let Some(b) = cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
        return b;
    }
    let b = Arc::new(through_disk(&key, || bake(m, p, seed_of(name))));
    if let Ok(mut c) = cache.lock() {
        // A language server lives through many colour edits, each tint its own maps (~0.6 MB):
        // past this many the cache starts again rather than grow without end.
        if c.len() >= 64 {
            c.clear();
        }
        c.insert(key, b.clone());
    }
    b
}

fn seed_of(name: &str) -> u32 {
    // FNV-1a: stable across runs and platforms (std's hasher is not).
    name.bytes().fold(0x811c_9dc5u32, |h, b| (h ^ u32::from(b)).wrapping_mul(0x0100_0193))
}

/// A hash of integer coordinates to [0, 1).
fn hash(x: i64, y: i64, seed: u32) -> f64 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ u64::from(seed).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise of period `px` × `py` cells (tileable), at cell coordinates (x, y).
fn noise(x: f64, y: f64, px: i64, py: i64, seed: u32) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let at = |i: i64, j: i64| hash((x0 as i64 + i).rem_euclid(px), (y0 as i64 + j).rem_euclid(py), seed);
    let top = at(0, 0) * (1.0 - sx) + at(1, 0) * sx;
    let bottom = at(0, 1) * (1.0 - sx) + at(1, 1) * sx;
    top * (1.0 - sy) + bottom * sy
}

/// Three octaves of [`noise`] over the tile (x, y in [0, 1)), `cells` cells across at the first.
fn fbm(x: f64, y: f64, cells: i64, seed: u32) -> f64 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut n = cells;
    for o in 0..3 {
        sum += amp * noise(x * n as f64, y * n as f64, n, n, seed.wrapping_add(o));
        amp *= 0.5;
        n *= 2;
    }
    sum / 0.875
}

/// One texel of a pattern: colour factor (per channel, multiplying the material's colour, or
/// replacing it with `joint` where `joint_mix` is 1), height in [0, 1] and roughness offset.
struct Texel {
    shade: f64,
    joint_mix: f64,
    height: f64,
    rough: f64,
}

/// Distance in metres from a running-bond block's edge: units `w` × `h`, rows offset by
/// `offset` of a unit; returns (block column, row, distance to the nearest joint).
fn bond(x: f64, y: f64, [tw, th]: [f64; 2], w: f64, h: f64, offset: f64) -> (i64, i64, f64) {
    let (mx, my) = (x * tw, y * th);
    let row = (my / h).floor();
    let shift = if (row as i64).rem_euclid(2) == 1 { offset * w } else { 0.0 };
    let cx = ((mx + shift) / w).floor();
    let (fx, fy) = ((mx + shift) - cx * w, my - row * h);
    let d = fx.min(w - fx).min(fy).min(h - fy);
    // Units counted within the tile, so the same unit comes back a tile later.
    let (cols, rows) = ((tw / w).round() as i64, (th / h).round() as i64);
    (cx as i64 % cols.max(1), (row as i64).rem_euclid(rows.max(1)), d)
}

/// A hash of the texel under tile coordinates (x, y), repeating with the tile.
fn texel_hash(x: f64, y: f64, seed: u32) -> f64 {
    let n = SIZE as i64;
    hash(((x * n as f64).floor() as i64).rem_euclid(n), ((y * n as f64).floor() as i64).rem_euclid(n), seed)
}

/// The pattern at tile coordinates (x, y): x across, y down the image, one tile a unit; every
/// pattern repeats with period 1 in both.
fn texel(p: Pattern, x: f64, y: f64, seed: u32) -> Texel {
    let tile = tile_m(p);
    let grain = fbm(x, y, 16, seed);
    match p {
        Pattern::Brick | Pattern::Ashlar => {
            let (w, h, joint) = if p == Pattern::Brick { (0.225, 0.075, 0.005) } else { (0.6, 0.3, 0.004) };
            let (c, r, d) = bond(x, y, tile, w, h, 0.5);
            let unit = hash(c, r, seed);
            let j = (1.0 - (d - joint) / 0.003).clamped(0.0, 1.0);
            let spread = if p == Pattern::Brick { 0.3 } else { 0.14 };
            Texel {
                shade: 1.0 - spread / 2.0 + spread * unit + 0.12 * (grain - 0.5),
                joint_mix: j,
                height: (1.0 - j) * (0.8 + 0.2 * grain),
                rough: 0.08 * j,
            }
        }
        Pattern::Plaster | Pattern::Speckle => {
            let fine = texel_hash(x, y, seed);
            let (g, f) = if p == Pattern::Plaster { (0.10, 0.04) } else { (0.18, 0.25) };
            Texel { shade: 1.0 - g / 2.0 + g * grain + f * (fine - 0.5), joint_mix: 0.0, height: grain, rough: 0.0 }
        }
        Pattern::Timber => {
            // Boards 0.15 m high running along u, grain stretched along them.
            let my = y * tile[1];
            let board = (my / 0.15).floor().rem_euclid((tile[1] / 0.15).round());
            let fy = my.rem_euclid(0.15);
            let streak = noise(x * 3.0, y * 64.0, 3, 64, seed.wrapping_add(board as u32));
            let ring = (streak * 14.0).sin() * 0.5 + 0.5;
            let gap = (1.0 - fy.min(0.15 - fy) / 0.004).clamped(0.0, 1.0);
            Texel {
                shade: (0.78 + 0.3 * ring + 0.12 * (hash(0, board as i64, seed) - 0.5)) * (1.0 - 0.45 * gap),
                joint_mix: 0.0,
                height: (1.0 - gap) * (0.85 + 0.15 * ring),
                rough: 0.0,
            }
        }
        Pattern::Concrete => {
            // Formwork panels 1.2 × 0.6 m with tie holes, pores.
            let (c, r, d) = bond(x, y, tile, 1.2, 0.6, 0.0);
            let seam = (1.0 - d / 0.003).clamped(0.0, 1.0);
            let pore = texel_hash(x, y, seed) > 0.985;
            Texel {
                shade: 0.93 + 0.1 * grain + 0.04 * (hash(c, r, seed) - 0.5)
                    - 0.12 * seam
                    - if pore { 0.25 } else { 0.0 },
                joint_mix: 0.0,
                height: 1.0 - 0.5 * seam - if pore { 0.6 } else { 0.0 },
                rough: 0.0,
            }
        }
        Pattern::RoofTile | Pattern::Slate | Pattern::Shingle => {
            // Courses down the slope (v grows down-slope): each unit's lower edge overlaps the
            // next course and casts a shadow; pantiles are curved across.
            let (w, h) = match p {
                Pattern::RoofTile => (0.3, 0.25),
                Pattern::Slate => (0.25, 0.2),
                _ => (0.2, 0.15),
            };
            let (c, r, d) = bond(x, y, tile, w, h, if p == Pattern::RoofTile { 0.0 } else { 0.5 });
            let my = y * tile[1];
            let fy = (my - (my / h).floor() * h) / h;
            let fx = ((x * tile[0] + if p == Pattern::RoofTile || r % 2 == 0 { 0.0 } else { w / 2.0 }) / w).fract();
            let curve = if p == Pattern::RoofTile { (std::f64::consts::PI * fx).sin() } else { 1.0 };
            let shadow = fy.powf(6.0);
            let edge = (1.0 - d / 0.004).clamped(0.0, 1.0);
            let streaks =
                if p == Pattern::Shingle { 0.15 * (noise(x * 8.0, y * 48.0, 8, 48, seed) - 0.5) } else { 0.0 };
            Texel {
                shade: (0.85 + 0.25 * hash(c, r, seed) + 0.08 * (grain - 0.5) + streaks)
                    * (1.0 - 0.4 * shadow)
                    * (0.8 + 0.2 * curve),
                joint_mix: 0.0,
                height: (0.3 + 0.5 * (1.0 - fy) + 0.2 * curve) * (1.0 - 0.5 * edge),
                rough: 0.0,
            }
        }
        Pattern::MetalSeam => {
            // Standing seams every 0.5 m along u.
            let mx = x * tile[0];
            let d = (mx - (mx / 0.5).round() * 0.5).abs();
            let seam = (1.0 - d / 0.02).clamped(0.0, 1.0);
            Texel { shade: 0.95 + 0.06 * grain + 0.1 * seam, joint_mix: 0.0, height: seam, rough: -0.1 * seam }
        }
        Pattern::Thatch => {
            let strand = noise(x * 40.0, y * 4.0, 40, 4, seed);
            let layer = (y * 5.0).fract();
            Texel {
                shade: (0.7 + 0.5 * strand) * (1.0 - 0.35 * layer.powf(4.0)),
                joint_mix: 0.0,
                height: strand * (1.0 - 0.5 * layer),
                rough: 0.0,
            }
        }
    }
}

fn png(rgb: &[u8]) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        // Fast (fdeflate): a tenth of the default level's time for a sixth more bytes.
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    // The buffer is exactly SIZE × SIZE RGB, so the encoder cannot refuse it.
    let _ = enc.write_image(rgb, SIZE as u32, SIZE as u32, image::ExtendedColorType::Rgb8);
    out
}

fn bake(m: &Material, p: Pattern, seed: u32) -> Baked {
    let n = SIZE;
    use rayon::prelude::*;
    // Every texel alone (no state between them), so the threads do not change a byte.
    let texels: Vec<Texel> = (0..n * n)
        .into_par_iter()
        .map(|i| texel(p, (i % n) as f64 / n as f64, (i / n) as f64 / n as f64, seed))
        .collect();
    // Mortar and pointing: a light warm grey whatever the brick.
    let joint = [0.56, 0.54, 0.50];
    let mut base = Vec::with_capacity(n * n * 3);
    let mut mr = Vec::with_capacity(n * n * 3);
    for t in &texels {
        for (c, j) in m.color.iter().zip(joint) {
            base.push(crate::colour::srgb(c * t.shade * (1.0 - t.joint_mix) + j * t.joint_mix));
        }
        mr.extend([
            0,
            ((m.roughness + t.rough).clamped(0.02, 1.0) * 255.0).round() as u8,
            (m.metallic * 255.0).round() as u8,
        ]);
    }
    // Normals from the height field's slopes (wrapping at the tile's edges); x along u, y up the
    // image (glTF's tangent space: +Y is the bitangent, up the surface).
    let h = |x: usize, y: usize| texels[(y % n) * n + (x % n)].height;
    let (sx, sy) = (tile_m(p)[0] / n as f64, tile_m(p)[1] / n as f64);
    // Relief: about 8 mm from the top of a brick to its joint.
    let depth = 0.008;
    let mut normal = Vec::with_capacity(n * n * 3);
    for y in 0..n {
        for x in 0..n {
            let dx = (h(x + 1, y) - h(x + n - 1, y)) * depth / (2.0 * sx);
            // Rows grow down the image; +Y is up it.
            let dy = (h(x, y + n - 1) - h(x, y + 1)) * depth / (2.0 * sy);
            let v = glam::DVec3::new(-dx, -dy, 1.0).normalize();
            normal.extend([v.x, v.y, v.z].map(|c| ((c * 0.5 + 0.5) * 255.0).round() as u8));
        }
    }
    let ((base_color, normal), metallic_roughness) =
        rayon::join(|| rayon::join(|| png(&base), || png(&normal)), || png(&mr));
    Baked { base_color, normal, metallic_roughness }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The disk cache's file reads back as the maps it was written from, and a file cut short or
    /// changed anywhere reads back as nothing (to be baked again).
    #[test]
    fn kept_maps_read_back_whole_or_not_at_all() {
        let b = bake(&brick(), Pattern::Brick, seed_of("brick_red"));
        let bytes = kept_bytes(&b);
        let back = read_kept(&bytes).unwrap();
        assert_eq!(
            (back.base_color, back.normal, back.metallic_roughness),
            (b.base_color, b.normal, b.metallic_roughness)
        );
        assert!(read_kept(&bytes[..bytes.len() - 1]).is_none());
        let mut changed = bytes.clone();
        let at = changed.len() / 2;
        changed[at] ^= 1;
        assert!(read_kept(&changed).is_none());
        assert!(read_kept(b"PBMAPS1\n").is_none());
        // Keys differ by what is baked.
        let dir = Path::new("/x");
        assert_ne!(disk_path(dir, "brick_red|a"), disk_path(dir, "brick_red|b"));
    }

    fn brick() -> Material {
        Material { color: [0.62, 0.26, 0.18], alpha: 1.0, metallic: 0.0, roughness: 0.9, masonry: true, pattern: None }
    }

    fn decode(png: &[u8]) -> image::RgbImage {
        image::load_from_memory(png).unwrap().to_rgb8()
    }

    #[test]
    fn the_same_material_bakes_the_same_bytes_and_another_tint_other_ones() {
        let a = bake(&brick(), Pattern::Brick, seed_of("brick_red"));
        let b = bake(&brick(), Pattern::Brick, seed_of("brick_red"));
        assert_eq!(a.base_color, b.base_color);
        assert_eq!(a.normal, b.normal);
        let mut white = brick();
        white.color = [0.9, 0.9, 0.9];
        assert_ne!(bake(&white, Pattern::Brick, seed_of("brick_red~eeeeee")).base_color, a.base_color);
    }

    #[test]
    fn a_brick_wall_has_mortar_joints_at_the_course_height() {
        // 8 courses a tile: the row at a course line is mortar (grey, recessed), mid-course is brick.
        let b = bake(&brick(), Pattern::Brick, 7);
        let img = decode(&b.base_color);
        assert_eq!(img.dimensions(), (SIZE as u32, SIZE as u32));
        let course = SIZE / 8;
        let mean_red = |row: usize| {
            (0..SIZE).map(|x| f64::from(img.get_pixel(x as u32, row as u32)[0])).sum::<f64>() / SIZE as f64
        };
        let mean_blue = |row: usize| {
            (0..SIZE).map(|x| f64::from(img.get_pixel(x as u32, row as u32)[2])).sum::<f64>() / SIZE as f64
        };
        let (joint, mid) = (course * 3, course * 3 + course / 2);
        assert!(
            mean_blue(joint) > mean_blue(mid) + 40.0,
            "mortar is grey, brick red: {} vs {}",
            mean_blue(joint),
            mean_blue(mid)
        );
        assert!(mean_red(mid) > mean_blue(mid) + 40.0);
        // Normals tilt at the joint's edges, face out mid-brick.
        let n = decode(&b.normal);
        let z = |row: usize| f64::from(n.get_pixel(SIZE as u32 / 3, row as u32)[2]);
        let edge = (joint - 3..=joint + 3).map(z).fold(f64::INFINITY, f64::min);
        assert!(z(mid) > 250.0 && edge < z(mid) - 20.0, "mid-brick {}, joint's edges {edge}", z(mid));
    }

    #[test]
    fn every_pattern_repeats_with_its_tile() {
        // The pattern a tile later, across or down, is the same: no seam where maps repeat.
        for p in [
            Pattern::Brick,
            Pattern::Ashlar,
            Pattern::Plaster,
            Pattern::Timber,
            Pattern::Concrete,
            Pattern::RoofTile,
            Pattern::Slate,
            Pattern::Shingle,
            Pattern::MetalSeam,
            Pattern::Thatch,
            Pattern::Speckle,
        ] {
            for i in 0..400 {
                let (x, y) = ((i % 20) as f64 / 20.0 + 0.013, (i / 20) as f64 / 20.0 + 0.007);
                let t = texel(p, x, y, 9);
                for (dx, dy) in [(1.0, 0.0), (0.0, 1.0)] {
                    let u = texel(p, x + dx, y + dy, 9);
                    assert!(
                        (t.height - u.height).abs() < 1e-6 && (t.shade - u.shade).abs() < 1e-6,
                        "{p:?} at ({x}, {y}) and a tile on ({dx}, {dy}): height {} / {}, shade {} / {}",
                        t.height,
                        u.height,
                        t.shade,
                        u.shade
                    );
                }
            }
        }
    }
}

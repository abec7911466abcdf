//! A small CPU rasteriser for looking at shells and built buildings without a 3D viewer: faces
//! coloured by role (or by orientation without labels) or by their material, textured where the
//! material has a base colour map (perspective-correct, trilinear over a mip chain, repeating),
//! Lambert-shaded, z-buffered, with role edges drawn as lines; views side by side. Pure: returns an
//! RGB image; the binary writes the PNG. Our own because it is a hundred lines and the pictures
//! must come out the same on every machine (no GPU, no driver).

use crate::num::Clamp;
use glam::{DVec2, DVec3, DVec4};
use image::{Rgb, RgbImage};

/// A triangle with its colour, and a line with its colour and width in pixels; the triangles
/// whose material has a base colour map have their texture in `textured` (by index; a shorter
/// list leaves the rest flat).
#[derive(Default)]
pub struct Scene {
    pub triangles: Vec<([DVec3; 3], [u8; 3])>,
    pub lines: Vec<(DVec3, DVec3, [u8; 3], u32)>,
    pub textured: Vec<Option<Textured>>,
    pub textures: Vec<Mips>,
}

/// A triangle's texture: which of the scene's, the texture coordinates at its corners, and the
/// material's base colour factor (linear RGBA) it multiplies.
#[derive(Debug, Clone, Copy)]
pub struct Textured {
    pub texture: usize,
    pub uv: [DVec2; 3],
    pub factor: [f32; 4],
}

/// A texture as a chain of levels, each half the size of the one before (a 2 × 2 box filter),
/// down to one texel; linear RGB.
#[derive(Debug, Clone)]
pub struct Mips {
    levels: Vec<(u32, u32, Vec<[f32; 3]>)>,
}

impl Mips {
    /// From an sRGB image (decoded to linear, as a renderer samples it).
    pub fn of(img: &image::RgbImage) -> Mips {
        let (w, h) = img.dimensions();
        let base: Vec<[f32; 3]> = img.pixels().map(|p| crate::colour::linear(p.0).map(|x| x as f32)).collect();
        let mut levels = vec![(w.max(1), h.max(1), base)];
        while let Some((w, h, px)) = levels.last().filter(|(w, h, _)| *w > 1 || *h > 1) {
            let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
            let at = |x: u32, y: u32| px[(y.min(h - 1) * w + x.min(w - 1)) as usize];
            let mut next = Vec::with_capacity((nw * nh) as usize);
            for y in 0..nh {
                for x in 0..nw {
                    let q = [at(2 * x, 2 * y), at(2 * x + 1, 2 * y), at(2 * x, 2 * y + 1), at(2 * x + 1, 2 * y + 1)];
                    next.push([0, 1, 2].map(|k| q.iter().map(|c| c[k]).sum::<f32>() / 4.0));
                }
            }
            levels.push((nw, nh, next));
        }
        Mips { levels }
    }

    fn size(&self) -> (f64, f64) {
        (f64::from(self.levels[0].0), f64::from(self.levels[0].1))
    }

    /// Bilinear in level `l`, repeating.
    fn bilinear(&self, l: usize, uv: DVec2) -> [f32; 3] {
        let (w, h, px) = &self.levels[l.min(self.levels.len() - 1)];
        let (x, y) = (uv.x * f64::from(*w) - 0.5, uv.y * f64::from(*h) - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let wrap = |v: f64, n: u32| (v.rem_euclid(f64::from(n))) as u32 % n;
        let (xa, xb, ya, yb) = (wrap(x0, *w), wrap(x0 + 1.0, *w), wrap(y0, *h), wrap(y0 + 1.0, *h));
        let at = |x: u32, y: u32| px[(y * w + x) as usize];
        let (a, b, c, d) = (at(xa, ya), at(xb, ya), at(xa, yb), at(xb, yb));
        [0, 1, 2].map(|k| {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bottom = c[k] + (d[k] - c[k]) * fx;
            top + (bottom - top) * fy
        })
    }

    /// Trilinear at level of detail `lod` (0 the full size; log2 of texels per pixel).
    fn sample(&self, uv: DVec2, lod: f64) -> [f32; 3] {
        let top = (self.levels.len() - 1) as f64;
        let lod = lod.clamped(0.0, top);
        let (l0, f) = (lod.floor() as usize, (lod - lod.floor()) as f32);
        let a = self.bilinear(l0, uv);
        if f <= 0.0 || l0 + 1 >= self.levels.len() {
            return a;
        }
        let b = self.bilinear(l0 + 1, uv);
        [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * f)
    }
}

/// A linear colour (with its alpha) as the picture shows it: sRGB-ish, a transparent one blended
/// with white.
fn display(c: [f32; 4]) -> [u8; 3] {
    let mix = |x: f32| ((x.max(0.0).powf(1.0 / 2.2) * c[3] + (1.0 - c[3]) * 0.92) * 255.0).clamped(0.0, 255.0) as u8;
    [mix(c[0]), mix(c[1]), mix(c[2])]
}

pub fn face_colour(role: &str) -> [u8; 3] {
    match role {
        "empty_wall" => [214, 206, 190],
        "floor" => [150, 112, 78],
        "flat_roof" => [110, 112, 122],
        "sloped_roof" => [178, 74, 52],
        "opening" => [238, 156, 40],
        "window" => [96, 160, 232],
        _ => [200, 200, 200],
    }
}

pub fn edge_colour(role: &str) -> Option<([u8; 3], u32)> {
    match role {
        "pillar" => Some(([220, 30, 30], 3)),
        "beam" => Some(([95, 55, 25], 2)),
        "railing" => Some(([30, 160, 60], 2)),
        "diagonal_brace" => Some(([140, 50, 170], 2)),
        "pipe" => Some(([20, 190, 200], 3)),
        _ => None,
    }
}

impl Scene {
    fn bounds(&self) -> (DVec3, DVec3) {
        crate::shell::bounds(self.triangles.iter().flat_map(|t| t.0).chain(self.lines.iter().flat_map(|l| [l.0, l.1])))
    }
}

/// The direction (radians from +X) of the scene's main horizontal axis, by principal components
/// in plan of its triangles' centroids weighted by their areas (so many small details do not
/// turn it); views are placed relative to it so a building is seen corner-on.
pub fn main_axis(scene: &Scene) -> f64 {
    let pts: Vec<(DVec3, f64)> = scene
        .triangles
        .iter()
        .map(|(t, _)| ((t[0] + t[1] + t[2]) / 3.0, (t[1] - t[0]).cross(t[2] - t[0]).length() / 2.0))
        .filter(|(_, a)| *a > 0.0)
        .collect();
    let total: f64 = pts.iter().map(|(_, a)| a).sum();
    if total <= 0.0 {
        return 0.0;
    }
    let m = pts.iter().map(|(p, a)| *p * *a).sum::<DVec3>() / total;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (p, a) in &pts {
        let d = *p - m;
        sxx += a * d.x * d.x;
        syy += a * d.y * d.y;
        sxy += a * d.x * d.y;
    }
    0.5 * (2.0 * sxy).atan2(sxx - syy)
}

/// Render the scene from `views` (azimuth relative to the main axis, elevation; degrees), each
/// `w × h`, side by side.
pub fn render(scene: &Scene, w: u32, h: u32, views: &[(f64, f64)]) -> RgbImage {
    render_zoomed(scene, w, h, views, 1.0)
}

/// [`render`] with the camera `zoom` times closer to the scene's centre along each view (a
/// close-up of the facade in the middle of the view at 3–4).
pub fn render_zoomed(scene: &Scene, w: u32, h: u32, views: &[(f64, f64)], zoom: f64) -> RgbImage {
    let mut img = RgbImage::from_pixel(w * views.len() as u32, h, Rgb([250, 250, 252]));
    let (lo, hi) = scene.bounds();
    let centre = (lo + hi) * 0.5;
    let radius = ((hi - lo).length() * 0.5).max(1e-6);
    let axis = main_axis(scene);
    for (k, (az, el)) in views.iter().enumerate() {
        let (az, el) = (az.to_radians() + axis, el.to_radians());
        let dir = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let fov = 35f64.to_radians();
        let dist = radius / (fov / 2.0).sin() * 0.92 / zoom.max(1e-3);
        let eye = centre + dir * dist;
        let view = glam::dcamera::rh::view::look_at_mat4(eye, centre, DVec3::Z);
        let proj = glam::dcamera::rh::proj::directx::perspective(fov, w as f64 / h as f64, dist * 0.05, dist * 3.0);
        let m = proj * view;
        let to_screen = |p: DVec3| -> DVec3 {
            let c: DVec4 = m * p.extend(1.0);
            let n = c.truncate() / c.w;
            DVec3::new((n.x + 1.0) * 0.5 * w as f64, (1.0 - n.y) * 0.5 * h as f64, n.z)
        };
        let clip_w = |p: DVec3| (m * p.extend(1.0)).w;
        let light = (dir + DVec3::new(0.3, -0.2, 0.6)).normalize();
        let mut zbuf = vec![f64::INFINITY; (w * h) as usize];
        let x0 = k as u32 * w;
        for (ti, (tri, colour)) in scene.triangles.iter().enumerate() {
            let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
            if n.length() == 0.0 {
                continue;
            }
            let shade = 0.45 + 0.55 * n.normalize().dot(light).abs();
            let c = colour.map(|x| (x as f64 * shade).min(255.0) as u8);
            let s = tri.map(to_screen);
            let (minx, maxx) = (
                s.iter().map(|p| p.x).fold(f64::INFINITY, f64::min),
                s.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max),
            );
            let (miny, maxy) = (
                s.iter().map(|p| p.y).fold(f64::INFINITY, f64::min),
                s.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max),
            );
            let area = (s[1].x - s[0].x) * (s[2].y - s[0].y) - (s[2].x - s[0].x) * (s[1].y - s[0].y);
            if area.abs() < 1e-12 {
                continue;
            }
            // A textured triangle: texture coordinates over w and 1/w interpolate linearly on the
            // screen (perspective-correct); the level of detail from how far a pixel step moves
            // them, in texels.
            let tex = scene.textured.get(ti).copied().flatten().and_then(|t| Some((t, scene.textures.get(t.texture)?)));
            let inv_w = tri.map(|p| 1.0 / clip_w(p).max(1e-9));
            let bary = |px: f64, py: f64| {
                let w0 = ((s[1].x - px) * (s[2].y - py) - (s[2].x - px) * (s[1].y - py)) / area;
                let w1 = ((s[2].x - px) * (s[0].y - py) - (s[0].x - px) * (s[2].y - py)) / area;
                [w0, w1, 1.0 - w0 - w1]
            };
            let uv_at = |t: &Textured, b: [f64; 3]| {
                let q: f64 = (0..3).map(|k| b[k] * inv_w[k]).sum();
                (0..3).map(|k| t.uv[k] * (b[k] * inv_w[k])).sum::<DVec2>() / q.max(1e-300)
            };
            for y in (miny.floor().max(0.0) as u32)..=(maxy.ceil().min(h as f64 - 1.0).max(0.0) as u32) {
                for x in (minx.floor().max(0.0) as u32)..=(maxx.ceil().min(w as f64 - 1.0).max(0.0) as u32) {
                    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                    let w0 = ((s[1].x - px) * (s[2].y - py) - (s[2].x - px) * (s[1].y - py)) / area;
                    let w1 = ((s[2].x - px) * (s[0].y - py) - (s[0].x - px) * (s[2].y - py)) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let z = w0 * s[0].z + w1 * s[1].z + w2 * s[2].z;
                    let i = (y * w + x) as usize;
                    if z < zbuf[i] {
                        zbuf[i] = z;
                        let c = match tex {
                            Some((t, mips)) => {
                                let uv = uv_at(&t, [w0, w1, w2]);
                                let (du, dv) = (uv_at(&t, bary(px + 1.0, py)) - uv, uv_at(&t, bary(px, py + 1.0)) - uv);
                                let (tw, th) = mips.size();
                                let step = |d: DVec2| (d.x * tw).hypot(d.y * th);
                                let lod = step(du).max(step(dv)).max(1e-12).log2();
                                let texel = mips.sample(uv, lod);
                                let f = t.factor;
                                let lit = display([f[0] * texel[0], f[1] * texel[1], f[2] * texel[2], f[3]]);
                                lit.map(|x| (f64::from(x) * shade).min(255.0) as u8)
                            }
                            None => c,
                        };
                        img.put_pixel(x0 + x, y, Rgb(c));
                    }
                }
            }
        }
        for (a, b, colour, width) in &scene.lines {
            let (sa, sb) = (to_screen(*a), to_screen(*b));
            let steps = ((sb.x - sa.x).abs().max((sb.y - sa.y).abs()).ceil() as usize).clamped(1, 8 * w as usize);
            for t in 0..=steps {
                let f = t as f64 / steps as f64;
                let p = sa + (sb - sa) * f;
                let r = *width as i64 / 2;
                for dy in -r..=r {
                    for dx in -r..=r {
                        let (x, y) = (p.x as i64 + dx, p.y as i64 + dy);
                        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                            continue;
                        }
                        let i = (y as u32 * w + x as u32) as usize;
                        // Lines win over the faces they lie on (a small depth bias).
                        if p.z <= zbuf[i] + 3e-4 {
                            img.put_pixel(x0 + x as u32, y as u32, Rgb(*colour));
                        }
                    }
                }
            }
        }
    }
    img
}

/// A scene of a loaded shell, coloured by the given face and edge roles (by loader ids) or, with
/// none, by orientation.
pub fn shell_scene(shell: &crate::shell::Shell, face_roles: Option<&[String]>, edge_roles: Option<&[String]>) -> Scene {
    let g = crate::graph::build(shell);
    let mut scene = Scene::default();
    for (i, f) in shell.faces.iter().enumerate() {
        let rings: Vec<Vec<DVec3>> =
            f.rings.iter().map(|r| r.iter().map(|&v| shell.vertices[v as usize]).collect()).collect();
        let all: Vec<DVec3> = rings.iter().flatten().copied().collect();
        let n = g.faces[i].normal;
        let colour = match face_roles.and_then(|r| r.get(i)) {
            Some(role) => face_colour(role),
            None if n.z.abs() > 0.9 => [120, 120, 130],
            None if n.z.abs() > 0.17 => [178, 74, 52],
            None => [214, 206, 190],
        };
        for t in crate::geom::triangulate(&rings, n) {
            scene.triangles.push(([all[t[0]], all[t[1]], all[t[2]]], colour));
        }
    }
    for (i, e) in shell.edges.iter().enumerate() {
        let (a, b) = (shell.vertices[e.v[0] as usize], shell.vertices[e.v[1] as usize]);
        let style = match edge_roles.and_then(|r| r.get(i)) {
            Some(role) => edge_colour(role),
            None if e.is_wire() => Some(([220, 30, 30], 3)),
            None => None,
        };
        match style {
            Some((c, width)) => scene.lines.push((a, b, c, width)),
            None => scene.lines.push((a, b, [70, 70, 80], 1)),
        }
    }
    scene
}

/// A scene of a glTF file as proxybuild writes it (or any glTF with PBR materials): every mesh
/// primitive by its base colour (transparent ones lightened), node transforms applied, turned
/// back to Z-up. `None` when the file holds no material (a bare shell: draw it as a shell).
pub fn gltf_scene(doc: &gltf::Document, buffers: &[gltf::buffer::Data]) -> Option<Scene> {
    use glam::DMat4;
    let scene = doc.default_scene().or_else(|| doc.scenes().next())?;
    if doc.materials().len() == 0 {
        return None;
    }
    // Y-up → Z-up: (x, y, z) ↦ (x, −z, y).
    let to_z =
        DMat4::from_cols_array(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let mut out = Scene::default();
    let mut stack: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, to_z)).collect();
    let mut origin: Option<DVec3> = None;
    // Each texture decoded once (its mip chain, and its mean colour for the flat fallback),
    // however many primitives use it.
    let mut decoded: std::collections::BTreeMap<usize, Option<(usize, [f32; 3])>> = Default::default();
    while let Some((node, parent)) = stack.pop() {
        let m = parent * DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        if let Some(mesh) = node.mesh() {
            for p in mesh.primitives() {
                let pbr = p.material().pbr_metallic_roughness();
                let factor = pbr.base_color_factor();
                let mut c = factor;
                // A base colour map (proxybuild's baked textures): sampled where the primitive
                // has texture coordinates, else drawn in its mean colour.
                let info = pbr.base_color_texture();
                let map = info.as_ref().and_then(|t| {
                    let tex = t.texture();
                    *decoded.entry(tex.index()).or_insert_with(|| {
                        let img = decode(&tex, buffers)?;
                        let mean = mean_colour(&img);
                        out.textures.push(Mips::of(&img));
                        Some((out.textures.len() - 1, mean))
                    })
                });
                if let Some((_, mean)) = map {
                    (0..3).for_each(|k| c[k] *= mean[k]);
                }
                let colour = display(c);
                let reader = p.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let uvs: Option<Vec<DVec2>> = info.as_ref().zip(map).and_then(|(t, _)| {
                    Some(
                        reader
                            .read_tex_coords(t.tex_coord())?
                            .into_f32()
                            .map(|q| DVec2::new(q[0].into(), q[1].into()))
                            .collect(),
                    )
                });
                let Some(pos) = reader.read_positions() else { continue };
                let pos: Vec<DVec3> =
                    pos.map(|q| m.transform_point3(DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64))).collect();
                let o = *origin.get_or_insert(pos.first().copied().unwrap_or(DVec3::ZERO));
                let idx: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..pos.len() as u32).collect(),
                };
                for t in idx.chunks_exact(3) {
                    let (Some(a), Some(b), Some(cc)) =
                        (pos.get(t[0] as usize), pos.get(t[1] as usize), pos.get(t[2] as usize))
                    else {
                        continue;
                    };
                    out.triangles.push(([*a - o, *b - o, *cc - o], colour));
                    let uv = uvs
                        .as_ref()
                        .and_then(|u| Some([*u.get(t[0] as usize)?, *u.get(t[1] as usize)?, *u.get(t[2] as usize)?]));
                    if let (Some(uv), Some((texture, _))) = (uv, map) {
                        out.textured.resize(out.triangles.len() - 1, None);
                        out.textured.push(Some(Textured { texture, uv, factor }));
                    }
                }
            }
        }
        stack.extend(node.children().map(|c| (c, m)));
    }
    Some(out)
}

/// A texture embedded in a buffer view, decoded (`None` for one by URI or one that does not
/// decode).
fn decode(t: &gltf::Texture, buffers: &[gltf::buffer::Data]) -> Option<image::RgbImage> {
    let gltf::image::Source::View { view, .. } = t.source().source() else { return None };
    let data = buffers.get(view.buffer().index())?;
    let bytes = data.0.get(view.offset()..view.offset() + view.length())?;
    Some(image::load_from_memory(bytes).ok()?.to_rgb8())
}

/// The mean linear colour of a texture.
fn mean_colour(img: &image::RgbImage) -> [f32; 3] {
    let n = f64::from(img.width()) * f64::from(img.height());
    let mut sum = [0f64; 3];
    for p in img.pixels() {
        // sRGB texels to linear, as a renderer samples them.
        let l = crate::colour::linear(p.0);
        (0..3).for_each(|k| sum[k] += l[k]);
    }
    sum.map(|v| (v / n.max(1.0)) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_triangle_is_drawn_in_its_colour_and_nothing_else_changes_outside() {
        let mut s = Scene::default();
        s.triangles.push(([DVec3::ZERO, DVec3::X * 10.0, DVec3::Y * 10.0], [255, 0, 0]));
        let img = render(&s, 100, 80, &[(0.0, 90.0 - 1e-3)]);
        let reddish = img.pixels().filter(|p| p.0[0] > 100 && p.0[1] < 50).count();
        assert!(reddish > 500, "{reddish}");
        assert_eq!(*img.get_pixel(0, 0), Rgb([250, 250, 252]));
    }

    /// A square seen from above, textured with a black and white checker: its texels show when
    /// they are large on the screen, and blend to grey (the mip chain) when the square repeats the
    /// texture hundreds of times, rather than aliasing into noise.
    #[test]
    fn textures_are_sampled_sharp_near_and_filtered_far() {
        let checker =
            image::RgbImage::from_fn(8, 8, |x, y| if (x / 4 + y / 4) % 2 == 0 { Rgb([0; 3]) } else { Rgb([255; 3]) });
        let square = |repeats: f64| {
            let mut s = Scene::default();
            s.textures.push(Mips::of(&checker));
            let (a, b, c, d) = (DVec3::ZERO, DVec3::X * 10.0, DVec3::new(10.0, 10.0, 0.0), DVec3::Y * 10.0);
            let uv = |p: DVec3| DVec2::new(p.x, p.y) / 10.0 * repeats;
            for t in [[a, b, c], [a, c, d]] {
                s.triangles.push((t, [128, 128, 128]));
                s.textured.push(Some(Textured { texture: 0, uv: t.map(uv), factor: [1.0; 4] }));
            }
            let img = render(&s, 120, 120, &[(0.0, 90.0 - 1e-3)]);
            let inner: Vec<f64> = (40..80)
                .flat_map(|y| (40..80).map(move |x| (x, y)))
                .map(|(x, y)| f64::from(img.get_pixel(x, y).0[0]))
                .collect();
            let mean = inner.iter().sum::<f64>() / inner.len() as f64;
            let var = inner.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / inner.len() as f64;
            (mean, var.sqrt())
        };
        let (_, near) = square(1.0);
        assert!(near > 60.0, "the checker shows: spread {near}");
        let (grey, far) = square(400.0);
        assert!(far < 12.0, "filtered: spread {far}");
        assert!((60.0..200.0).contains(&grey), "to grey: {grey}");
    }
}

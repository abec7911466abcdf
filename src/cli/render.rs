//! `proxybuild render`: a shell drawn to PNG coloured by role, or a built GLB in its materials.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ModelArgs, ShellArgs, print_out};
use proxybuild::shell;

#[derive(Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub shell: ShellArgs,
    /// Role labels (NAME.labels.json, as `dataset` writes them).
    #[arg(long, conflicts_with = "predict")]
    pub labels: Option<PathBuf>,
    /// Colour by the roles the model predicts (the shipped one, or --model).
    #[arg(long)]
    pub predict: bool,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Output PNG.
    #[arg(short, long)]
    pub out: PathBuf,
    /// Size of each of the two views in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    pub size: (u32, u32),
    /// A built GLB: the camera this many times closer (1–16; 3–4 shows a facade's middle close up).
    #[arg(long, default_value_t = 1.0, value_parser = parse_zoom)]
    pub zoom: f64,
    /// A built GLB: only this one of its three views (1–3).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3))]
    pub view: Option<u8>,
}

fn parse_zoom(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(z) if (1.0..=16.0).contains(&z) => Ok(z),
        _ => Err(format!("'{s}': a zoom from 1 to 16")),
    }
}

pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT"))?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| "bad width")?, h.parse().map_err(|_| "bad height")?);
    if (16..=8192).contains(&w) && (16..=8192).contains(&h) { Ok((w, h)) } else { Err("sizes must be 16..8192".into()) }
}

pub fn run(a: RenderArgs) -> Result<(), Failure> {
    let bad = |msg: String| Failure { code: 2, error: anyhow::anyhow!(msg) };
    // A built building (a glTF with materials) is drawn in its materials, from three views.
    let ext = a.shell.shell.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
    if a.labels.is_none() && !a.predict && (ext == "glb" || ext == "gltf") {
        let (doc, buffers, _) = gltf::import(&a.shell.shell)
            .map_err(|e| bad(format!("{}: cannot read glTF: {e}", a.shell.shell.display())))?;
        if let Some(scene) = proxybuild::render::gltf_scene(&doc, &buffers) {
            let views = [(-60.0, 25.0), (120.0, 25.0), (20.0, 55.0)];
            let views = match a.view {
                Some(k) => &views[k as usize - 1..k as usize],
                None => &views[..],
            };
            let img = proxybuild::render::render_zoomed(&scene, a.size.0, a.size.1, views, a.zoom);
            return write_png(&img, &a.out);
        }
    }
    let shells = shell::load(&a.shell.shell, &a.shell.options())?;
    let labels = match &a.labels {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).map_err(|e| bad(format!("{}: cannot read file: {e}", p.display())))?;
            let l: proxybuild::dataset::labelled::LabelsIn = serde_json::from_str(&text)
                .map_err(|e| bad(format!("{}:{}: malformed labels: {e}", p.display(), e.line())))?;
            Some((p, l))
        }
        None => None,
    };
    let roles = proxybuild::roles::RoleTable::shipped();
    let model = if a.predict { Some(a.model.load(&roles)?) } else { None };
    let mut scene = proxybuild::render::Scene::default();
    for s in &shells {
        let (faces, edges) = match (&labels, &model) {
            (Some((p, l)), _) => {
                let (f, e) = l.for_shell(s).map_err(|m| bad(format!("{}: {m}", p.display())))?;
                (Some(f), Some(e))
            }
            (None, Some(m)) => {
                let g = proxybuild::graph::build(s);
                let p = m.predict_shell(s, &g);
                let f = p.face_roles().into_iter().map(|r| roles.face[r].name.clone()).collect::<Vec<_>>();
                let e = p.edge_roles().into_iter().map(|r| roles.edge[r].name.clone()).collect::<Vec<_>>();
                (Some(f), Some(e))
            }
            (None, None) => (None, None),
        };
        let part = proxybuild::render::shell_scene(s, faces.as_deref(), edges.as_deref());
        // Shells of one file are drawn where they stand relative to each other.
        let shift = s.origin - shells[0].origin;
        scene.triangles.extend(part.triangles.into_iter().map(|(t, c)| (t.map(|p| p + shift), c)));
        scene.lines.extend(part.lines.into_iter().map(|(x, y, c, w)| (x + shift, y + shift, c, w)));
    }
    let img = proxybuild::render::render(&scene, a.size.0, a.size.1, &[(-60.0, 28.0), (120.0, 28.0)]);
    write_png(&img, &a.out)
}

fn write_png(img: &image::RgbImage, out: &std::path::Path) -> Result<(), Failure> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Failure { code: 1, error: e.into() })?;
    proxybuild::io::write_atomic(out, &png)
        .map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", out.display()) })?;
    print_out(&format!("{}\n", out.display()))
}

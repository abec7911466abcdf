//! Wavefront OBJ: `v`, `f` (n-gons, `v/vt/vn` forms, negative indices), `l` polylines (wire
//! edges), `o` and `g` names (kept as each face's source object), `usemtl` (each face's material:
//! triangles of different materials are not merged). Other statements (`vt`, `vn`, `mtllib`,
//! `s`, …) are ignored. One file is one shell; `--object` keeps the faces of
//! one `o`/`g` name. A hand-written reader, because errors must name the line and the crates
//! (tobj, obj-rs) report neither lines nor out-of-range indices in a way a user can act on.

use std::path::Path;

use glam::DVec3;

use super::{FaceSource, LoadOptions, RawFace, RawShell, UpAxis, check_finite, limits};
use crate::error::{LoadError, LoadErrorKind, Location};

pub fn parse(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Vec<RawShell>, LoadError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|b| **b == b'\n').count() + 1;
        LoadError::new(path, Some(Location::Line(line)), malformed("the file is not UTF-8 text"))
    })?;
    let mut positions: Vec<DVec3> = Vec::new();
    // The most decimals any coordinate is written with (`precision` below).
    let mut decimals = 0u32;
    let mut faces: Vec<RawFace> = Vec::new();
    let mut wires: Vec<Vec<u32>> = Vec::new();
    let mut object: Option<String> = None;
    let mut group: Option<String> = None;
    let mut material: Option<String> = None;
    let mut names: Vec<String> = Vec::new();
    let mut face_count = 0usize;

    for (ln, raw_line) in text.lines().enumerate() {
        let line_no = ln + 1;
        let at = |kind| LoadError::new(path, Some(Location::Line(line_no)), kind);
        let line = raw_line.split('#').next().unwrap_or("").trim();
        let mut tokens = line.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else { continue };
        match keyword {
            "v" => {
                let mut c = [0.0f64; 3];
                for (k, slot) in c.iter_mut().enumerate() {
                    let tok =
                        tokens.next().ok_or_else(|| at(malformed(&format!("vertex needs 3 coordinates, got {k}"))))?;
                    *slot =
                        tok.parse::<f64>().ok().ok_or_else(|| at(malformed(&format!("'{tok}' is not a number"))))?;
                    decimals = decimals.max(written_decimals(tok));
                }
                let p = match opts.up {
                    UpAxis::Y => super::up::y_to_z(DVec3::from(c)),
                    UpAxis::Z | UpAxis::Auto => DVec3::from(c),
                };
                positions.push(check_finite(p, path, Some(Location::Line(line_no)))?);
                if positions.len() > limits::MAX_VERTICES {
                    return Err(at(LoadErrorKind::TooLarge {
                        what: "vertices",
                        value: positions.len(),
                        limit: limits::MAX_VERTICES,
                    }));
                }
            }
            "f" | "l" => {
                let mut ring = Vec::new();
                for tok in tokens {
                    let idx = tok.split('/').next().unwrap_or("");
                    let i: i64 = idx.parse().map_err(|_| at(malformed(&format!("'{tok}' is not a vertex index"))))?;
                    let n = positions.len() as i64;
                    let resolved = if i > 0 {
                        i - 1
                    } else if i < 0 {
                        n + i
                    } else {
                        -1
                    };
                    if resolved < 0 || resolved >= n {
                        return Err(at(LoadErrorKind::IndexOutOfRange {
                            index: i,
                            count: positions.len(),
                            what: "vertices defined so far",
                        }));
                    }
                    ring.push(resolved as u32);
                    if ring.len() > limits::MAX_RING_VERTICES {
                        return Err(at(LoadErrorKind::TooLarge {
                            what: "vertices in one face",
                            value: ring.len(),
                            limit: limits::MAX_RING_VERTICES,
                        }));
                    }
                }
                let src_obj = group.clone().or_else(|| object.clone());
                let keep = opts.object.as_ref().is_none_or(|w| object.as_ref() == Some(w) || group.as_ref() == Some(w));
                if keyword == "f" {
                    if ring.len() < 3 {
                        return Err(at(malformed(&format!("a face needs at least 3 vertices, got {}", ring.len()))));
                    }
                    if keep {
                        faces.push(RawFace {
                            rings: vec![ring],
                            source: FaceSource {
                                object: src_obj,
                                surface: Some(face_count),
                                label: None,
                                line: Some(line_no),
                                material: material.clone(),
                                opening: None,
                            },
                        });
                    }
                    face_count += 1;
                    if face_count > limits::MAX_FACES {
                        return Err(at(LoadErrorKind::TooLarge {
                            what: "faces",
                            value: face_count,
                            limit: limits::MAX_FACES,
                        }));
                    }
                } else {
                    if ring.len() < 2 {
                        return Err(at(malformed("a line needs at least 2 vertices")));
                    }
                    if keep {
                        wires.push(ring);
                    }
                }
            }
            "o" | "g" => {
                let name = tokens.collect::<Vec<_>>().join(" ");
                let name = (!name.is_empty()).then_some(name);
                if let Some(n) = &name
                    && !names.contains(n)
                {
                    names.push(n.clone());
                }
                if keyword == "o" {
                    object = name;
                    group = None;
                } else {
                    group = name;
                }
            }
            "usemtl" => {
                let name = tokens.collect::<Vec<_>>().join(" ");
                material = (!name.is_empty()).then_some(name);
            }
            "vt" | "vn" | "vp" | "mtllib" | "s" | "p" | "cstype" | "deg" | "curv" | "surf" | "parm" | "end" => {}
            other => {
                tracing::debug!("{}:{line_no}: ignoring OBJ statement '{other}'", path.display());
            }
        }
    }
    if let Some(w) = &opts.object
        && faces.is_empty()
        && wires.is_empty()
    {
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        return Err(LoadError::new(
            path,
            None,
            LoadErrorKind::UnknownObject { wanted: w.clone(), hint: super::object_hint(w, &names) },
        ));
    }
    if faces.is_empty() && wires.is_empty() {
        return Err(LoadError::new(path, None, LoadErrorKind::NoFaces(" (no 'f' or 'l' statement)".into())));
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    // `up auto`: Y up where the shape says so (`shell::up`), else Z as read.
    let up = (opts.up == UpAxis::Auto).then(|| {
        let rings: Vec<Vec<Vec<u32>>> = faces.iter().map(|f| f.rings.clone()).collect();
        super::up::detect(&positions, &rings)
    });
    if up.is_some_and(|d| d.axis == UpAxis::Y) {
        positions.iter_mut().for_each(|p| *p = super::up::y_to_z(*p));
    }
    // Coordinates written with at most 1–9 decimals are rounded to that grid (a millimetre for
    // three); capped at a centimetre like CityJSON's transform, none when written as integers.
    let precision = (1..=9).contains(&decimals).then(|| 10f64.powi(-(decimals as i32)).min(0.01));
    Ok(vec![RawShell {
        object: opts.object.clone().or(stem),
        positions,
        faces,
        wires,
        up,
        precision,
        ..Default::default()
    }])
}

/// Digits after the decimal point as a coordinate is written (`12.340` → 3, `7` → 0), at most
/// 10; exponent notation (`1e-3`) counts as 10, a grid too fine to say.
fn written_decimals(tok: &str) -> u32 {
    if tok.contains(['e', 'E']) {
        return 10;
    }
    tok.split_once('.').map_or(0, |(_, frac)| frac.len().min(10) as u32)
}

fn malformed(message: &str) -> LoadErrorKind {
    LoadErrorKind::Malformed { format: "OBJ", message: message.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<RawShell>, LoadError> {
        parse(Path::new("t.obj"), text.as_bytes(), &LoadOptions::default())
    }

    #[test]
    fn ngons_groups_lines_and_negative_indices() {
        let shells = read(
            "# comment\no house\nv 0 0 0\nv 4 0 0\nv 4 3 0\nv 2 5 0\nv 0 3 0\ng walls\nf 1/1/1 2//2 3 4 5\nv 0 0 3\nl -1 1\n",
        )
        .unwrap();
        assert_eq!(shells.len(), 1);
        let s = &shells[0];
        assert_eq!(s.faces.len(), 1);
        assert_eq!(s.faces[0].rings[0], vec![0, 1, 2, 3, 4]);
        assert_eq!(s.faces[0].source.object.as_deref(), Some("walls"));
        assert_eq!(s.faces[0].source.line, Some(9));
        assert_eq!(s.wires, vec![vec![5, 0]]);
    }

    /// The grid the coordinates are written on is the file's precision.
    #[test]
    fn the_precision_is_the_finest_grid_written() {
        let precision = |v: &str| read(&format!("{v}f 1 2 3\n")).unwrap()[0].precision;
        assert_eq!(precision("v 0 0 0\nv 4 0 0\nv 0 3 0\n"), None, "integers");
        assert_eq!(precision("v 0.5 0 0\nv 4.125 0 0\nv 0 3.25 0\n"), Some(0.001));
        assert_eq!(precision("v 0.5 0 0\nv 4.1 0 0\nv 0 3.2 0\n"), Some(0.01), "a decimetre grid caps at 1 cm");
        assert_eq!(precision("v 0.000001 0 0\nv 4 0 0\nv 0 3 0\n"), Some(1e-6));
        assert_eq!(precision("v 1e-3 0 0\nv 4 0 0\nv 0 3 0\n"), None, "exponent notation");
    }

    #[test]
    fn y_up_is_turned_to_z_up() {
        let opts = LoadOptions { up: UpAxis::Y, ..Default::default() };
        let s = parse(Path::new("t.obj"), b"v 1 2 3\nv 0 0 0\nv 1 0 0\nf 1 2 3\n", &opts).unwrap();
        assert_eq!(s[0].positions[0], DVec3::new(1.0, -3.0, 2.0));
    }

    #[test]
    fn errors_name_the_line() {
        let e = read("v 0 0 0\nv 1 0 0\nf 1 2 9\n").unwrap_err();
        assert_eq!(e.location, Some(Location::Line(3)));
        assert!(e.to_string().starts_with("t.obj:3: index 9 is out of range"), "{e}");
        let e = read("v 0 0\n").unwrap_err();
        assert!(e.to_string().contains("t.obj:1: malformed OBJ: vertex needs 3 coordinates"), "{e}");
        let e = read("v 0 0 nan\n").unwrap_err();
        assert!(matches!(e.kind, LoadErrorKind::NonFinite(_)), "{e}");
        let e = read("v 0 0 1e999\n").unwrap_err();
        assert!(matches!(e.kind, LoadErrorKind::NonFinite(_)), "{e}");
        let e = read("v 0 0 x\n").unwrap_err();
        assert!(e.to_string().contains("'x' is not a number"), "{e}");
        let e = read("v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
        assert!(e.to_string().contains("at least 3 vertices"), "{e}");
        let e = read("v 0 0 0\n").unwrap_err();
        assert!(matches!(e.kind, LoadErrorKind::NoFaces(_)), "{e}");
    }

    #[test]
    fn object_selection() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\no a\nf 1 2 3\no b\nf 1 3 2\n";
        let opts = LoadOptions { object: Some("b".into()), ..Default::default() };
        let s = parse(Path::new("t.obj"), text.as_bytes(), &opts).unwrap();
        assert_eq!(s[0].faces.len(), 1);
        assert_eq!(s[0].faces[0].rings[0], vec![0, 2, 1]);
        let opts = LoadOptions { object: Some("bb".into()), ..Default::default() };
        let e = parse(Path::new("t.obj"), text.as_bytes(), &opts).unwrap_err();
        assert!(e.to_string().contains("did you mean 'b'"), "{e}");
    }
}

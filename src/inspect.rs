//! The report of `proxybuild inspect`: counts per shell and, for `--json`, every face and edge.
//! Its JSON shape is documented in `docs/inspect.md`; users script against it, so fields are
//! only ever added.

use serde::Serialize;

use crate::graph::{self, Graph};
use crate::shell::{FaceSource, Shell};

#[derive(Debug, Serialize)]
pub struct Report {
    pub file: String,
    pub shells: Vec<ShellReport>,
}

#[derive(Debug, Serialize)]
pub struct Counts {
    pub vertices: usize,
    pub faces: usize,
    pub edges: usize,
    pub incidences: usize,
    pub adjacencies: usize,
    pub boundary_edges: usize,
    pub non_manifold_edges: usize,
    pub wire_edges: usize,
    pub dropped_faces: usize,
    pub tjunction_splits: usize,
    /// Input triangles merged into another one's polygon (`shell::merge`): faces + dropped +
    /// merged is the number of faces the file gave.
    pub merged_triangles: usize,
    /// Connected pieces of the shell.
    pub components: usize,
}

#[derive(Debug, Serialize)]
pub struct ShellReport {
    pub object: Option<String>,
    /// World position of the local frame's origin (footprint centroid on the ground).
    pub origin: [f64; 3],
    /// Local-frame bounding box.
    pub bbox: [[f64; 3]; 2],
    pub weld_tolerance: f64,
    pub counts: Counts,
    pub dropped: Vec<crate::shell::DroppedFace>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faces: Option<Vec<FaceReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edges: Option<Vec<EdgeReport>>,
}

#[derive(Debug, Serialize)]
pub struct FaceReport {
    pub id: usize,
    pub vertex_count: usize,
    pub holes: usize,
    pub area: f64,
    pub normal: [f64; 3],
    pub centre: [f64; 3],
    pub width_u: f64,
    pub height_v: f64,
    pub planarity: f64,
    pub edges: Vec<u32>,
    pub source: FaceSource,
    /// Input indices of the other triangles merged into this polygon, if it was merged.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub merged: Vec<usize>,
}

#[derive(Debug, Serialize)]
pub struct EdgeReport {
    pub id: usize,
    pub v: [u32; 2],
    pub length: f64,
    /// Degrees; null for boundary and wire edges.
    pub dihedral: Option<f64>,
    pub faces: Vec<u32>,
    pub boundary: bool,
    pub non_manifold: bool,
    pub wire: bool,
}

use crate::geom::round6 as round;

fn r3(v: glam::DVec3) -> [f64; 3] {
    [round(v.x), round(v.y), round(v.z)]
}

pub fn shell_report(shell: &Shell, detail: bool) -> ShellReport {
    let g: Graph = graph::build(shell);
    let (lo, hi) = shell.bounds();
    let counts = Counts {
        vertices: shell.vertices.len(),
        faces: shell.faces.len(),
        edges: shell.edges.len(),
        incidences: shell.incidence.len(),
        adjacencies: shell.adjacency.len(),
        boundary_edges: shell.edges.iter().filter(|e| e.is_boundary()).count(),
        non_manifold_edges: shell.edges.iter().filter(|e| e.is_non_manifold()).count(),
        wire_edges: shell.edges.iter().filter(|e| e.is_wire()).count(),
        dropped_faces: shell.dropped.len(),
        tjunction_splits: shell.tjunction_splits,
        merged_triangles: shell
            .faces
            .iter()
            .map(|f| f.merged.len())
            .chain(shell.dropped.iter().map(|d| d.merged.len()))
            .sum(),
        components: shell.components(),
    };
    let faces = detail.then(|| {
        shell
            .faces
            .iter()
            .zip(&g.faces)
            .enumerate()
            .map(|(id, (f, m))| FaceReport {
                id,
                vertex_count: f.rings.iter().map(Vec::len).sum(),
                holes: f.rings.len() - 1,
                area: round(m.area),
                normal: r3(m.normal),
                centre: r3(m.centre),
                width_u: round(m.width_u),
                height_v: round(m.height_v),
                planarity: round(m.planarity),
                edges: f.edges.clone(),
                source: f.source.clone(),
                merged: f.merged.clone(),
            })
            .collect()
    });
    let edges = detail.then(|| {
        shell
            .edges
            .iter()
            .zip(&g.edges)
            .enumerate()
            .map(|(id, (e, m))| EdgeReport {
                id,
                v: e.v,
                length: round(m.length),
                dihedral: m.dihedral.map(|d| round(d.to_degrees())),
                faces: e.faces.clone(),
                boundary: e.is_boundary(),
                non_manifold: e.is_non_manifold(),
                wire: e.is_wire(),
            })
            .collect()
    });
    ShellReport {
        object: shell.object.clone(),
        origin: [shell.origin.x, shell.origin.y, shell.origin.z],
        bbox: [r3(lo), r3(hi)],
        weld_tolerance: shell.weld_tolerance,
        counts,
        dropped: shell.dropped.clone(),
        faces,
        edges,
    }
}

/// Human-readable summary, one block per shell.
pub fn human(report: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "{}: {} shell(s)", report.file, report.shells.len());
    for sh in &report.shells {
        let c = &sh.counts;
        let size = [sh.bbox[1][0] - sh.bbox[0][0], sh.bbox[1][1] - sh.bbox[0][1], sh.bbox[1][2] - sh.bbox[0][2]];
        let _ = writeln!(s, "shell {}", sh.object.as_deref().unwrap_or("(unnamed)"));
        let _ = writeln!(s, "  faces {:>6}   edges {:>6}   vertices {:>6}", c.faces, c.edges, c.vertices);
        let _ = writeln!(s, "  incidences {:>6}   adjacencies {:>6}", c.incidences, c.adjacencies);
        let _ = writeln!(
            s,
            "  boundary edges {}   non-manifold edges {}   wire edges {}   T-junction splits {}",
            c.boundary_edges, c.non_manifold_edges, c.wire_edges, c.tjunction_splits
        );
        let _ = writeln!(
            s,
            "  connected components {}   dropped faces {}   merged triangles {}",
            c.components, c.dropped_faces, c.merged_triangles
        );
        for d in &sh.dropped {
            let _ = writeln!(s, "    input face {}: {}", d.input_index, d.reason);
        }
        let _ = writeln!(
            s,
            "  size {:.3} × {:.3} × {:.3} m   origin ({:.3}, {:.3}, {:.3})",
            size[0], size[1], size[2], sh.origin[0], sh.origin[1], sh.origin[2]
        );
    }
    s
}

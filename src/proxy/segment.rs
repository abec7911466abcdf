//! Large shells predicted in overlapping clipped segments, as the paper evaluates 3D BAG.
//!
//! The features are relative to the shell's extent (lengths over its largest bbox side, heights
//! over its height span), which the generator's buildings (≤ ~60 m) set the range of. A block of
//! 250 m, or a tile's largest building, would put every face far outside it. So a shell whose plan
//! is wider than [`SEGMENT_M`] × 1.5 is cut into square cells of [`SEGMENT_M`]; each cell's faces
//! (by their centre) are predicted in a sub-shell of the faces within [`MARGIN_M`] around the
//! cell, so each face sees its neighbours, and take that prediction. Edges take their first face's
//! cell (wires their midpoint's). A face or edge a segment loses (a sub-shell drops a face the
//! whole keeps) keeps the whole shell's prediction, which is computed first.

use std::collections::HashMap;

use glam::DVec3;

use super::{Model, Prediction};
use crate::graph::{self, Graph};
use crate::shell::{FaceSource, RawFace, RawShell, Shell, topology};

/// Side of a segment's cell, metres.
pub const SEGMENT_M: f64 = 60.0;
/// Context around a cell that its faces are predicted with, metres.
pub const MARGIN_M: f64 = 12.0;

impl Model {
    /// The prediction for a shell (slope ranges applied unless the model is raw): in segments
    /// when its plan is wider than 1.5 segments, else in one pass.
    pub fn predict_shell(&self, shell: &Shell, g: &Graph) -> Prediction {
        let p = self.predict_shell_raw(shell, g);
        if self.raw { p } else { self.admit(p, g) }
    }

    /// Predictions for many shells: the small ones in batches of 16, the large in segments.
    pub fn predict_shells(&self, shells: &[(&Shell, &Graph)]) -> Vec<Prediction> {
        let mut out: Vec<Option<Prediction>> = vec![None; shells.len()];
        let small: Vec<usize> = (0..shells.len()).filter(|&i| !is_large(shells[i].0)).collect();
        for chunk in small.chunks(16) {
            let refs: Vec<&Graph> = chunk.iter().map(|&i| shells[i].1).collect();
            for (&i, p) in chunk.iter().zip(self.predict_many(&refs)) {
                out[i] = Some(p);
            }
        }
        shells.iter().zip(out).map(|((s, g), p)| p.unwrap_or_else(|| self.predict_shell(s, g))).collect()
    }

    /// The network's own prediction for a shell, in segments where it is large.
    pub fn predict_shell_raw(&self, shell: &Shell, g: &Graph) -> Prediction {
        let mut whole = self.predict_raw(g);
        let segments = segments(shell, g);
        if segments.is_empty() {
            return whole;
        }
        let graphs: Vec<Graph> = segments.iter().map(|s| graph::build(&s.sub)).collect();
        let edge_of: HashMap<[u32; 2], usize> = shell.edges.iter().enumerate().map(|(i, e)| (e.v, i)).collect();
        for chunk in segments.iter().zip(&graphs).collect::<Vec<_>>().chunks(8) {
            let refs: Vec<&Graph> = chunk.iter().map(|(_, g)| *g).collect();
            for ((seg, _), p) in chunk.iter().zip(self.predict_many_raw(&refs)) {
                for (k, f) in seg.sub.faces.iter().enumerate() {
                    let orig = seg.faces[f.input_index];
                    if seg.core_face[f.input_index] {
                        whole.face[orig] = p.face[k].clone();
                        if let (Some(dst), Some(src)) = (whole.face_logits.get_mut(orig), p.face_logits.get(k)) {
                            *dst = src.clone();
                        }
                    }
                }
                for (k, e) in seg.sub.edges.iter().enumerate() {
                    let v = e.v.map(|i| seg.sub.input_vertex[i as usize]);
                    let Some(&orig) = edge_of.get(&[v[0].min(v[1]), v[0].max(v[1])]) else { continue };
                    if seg.core_edge.get(&orig).copied().unwrap_or(false) {
                        whole.edge[orig] = p.edge[k].clone();
                    }
                }
            }
        }
        whole
    }
}

/// One segment: the sub-shell, its faces' ids in the whole shell (by the sub-shell's input
/// index), which of them lie in its cell, and which whole-shell edges take its prediction.
struct Segment {
    sub: Shell,
    faces: Vec<usize>,
    core_face: Vec<bool>,
    core_edge: HashMap<usize, bool>,
}

/// Whether a shell's plan is wider than 1.5 segments.
pub fn is_large(shell: &Shell) -> bool {
    let (lo, hi) = shell.bounds();
    (hi.x - lo.x).max(hi.y - lo.y) > 1.5 * SEGMENT_M
}

/// The segments of a shell wider than 1.5 cells; none for a smaller one.
fn segments(shell: &Shell, g: &Graph) -> Vec<Segment> {
    if !is_large(shell) || shell.faces.is_empty() {
        return Vec::new();
    }
    let (lo, _) = shell.bounds();
    let cell = |p: DVec3| (((p.x - lo.x) / SEGMENT_M).floor() as i64, ((p.y - lo.y) / SEGMENT_M).floor() as i64);
    let mut cells: Vec<(i64, i64)> = g.faces.iter().map(|m| cell(m.centre)).collect();
    cells.sort_unstable();
    cells.dedup();
    // Each edge's cell: its first face's, else (a wire) its midpoint's.
    let edge_cell: Vec<(i64, i64)> = shell
        .edges
        .iter()
        .enumerate()
        .map(|(i, e)| match e.faces.first() {
            Some(&f) => cell(g.faces[f as usize].centre),
            None => cell((g.edges[i].a + g.edges[i].b) * 0.5),
        })
        .collect();
    let mut out = Vec::new();
    for c in cells {
        let (x0, y0) = (lo.x + c.0 as f64 * SEGMENT_M - MARGIN_M, lo.y + c.1 as f64 * SEGMENT_M - MARGIN_M);
        let (x1, y1) = (x0 + SEGMENT_M + 2.0 * MARGIN_M, y0 + SEGMENT_M + 2.0 * MARGIN_M);
        let inside = |p: DVec3| (x0..=x1).contains(&p.x) && (y0..=y1).contains(&p.y);
        let faces: Vec<usize> = (0..shell.faces.len()).filter(|&f| inside(g.faces[f].centre)).collect();
        if faces.is_empty() {
            continue;
        }
        let raw = RawShell {
            object: shell.object.clone(),
            positions: shell.vertices.clone(),
            faces: faces
                .iter()
                .map(|&f| RawFace { rings: shell.faces[f].rings.clone(), source: FaceSource::default() })
                .collect(),
            wires: shell
                .edges
                .iter()
                .enumerate()
                .filter(|(i, e)| e.faces.is_empty() && inside((g.edges[*i].a + g.edges[*i].b) * 0.5))
                .map(|(_, e)| e.v.to_vec())
                .collect(),
            up: None,
            precision: None,
            attributes: Default::default(),
            provenance: shell.provenance.clone(),
        };
        // The whole shell's welding tolerance, relative to the segment's size.
        let (slo, shi) = crate::shell::bounds(
            faces.iter().flat_map(|&f| shell.faces[f].rings.iter().flatten()).map(|&v| shell.vertices[v as usize]),
        );
        let rel = shell.weld_tolerance / (shi - slo).length().max(1e-9);
        let Ok(sub) = topology::build_shell(raw, rel) else { continue };
        let core_face = faces.iter().map(|&f| cell(g.faces[f].centre) == c).collect();
        let core_edge = edge_cell.iter().enumerate().filter(|(_, ec)| **ec == c).map(|(i, _)| (i, true)).collect();
        out.push(Segment { sub, faces, core_face, core_edge });
    }
    out
}

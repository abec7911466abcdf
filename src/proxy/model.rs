//! The face–edge bigraph encoder (paper §3.2, appendix A) in burn: projections φ_f, φ_e to the
//! hidden size, a global state g⁰ = φ_g(mean h_f ‖ mean h_e ‖ bbox size), L rounds of EdgeBlock →
//! FaceBlock → GlobalBlock with mean aggregation (gather with `select`, scatter-add with
//! `select_assign`), and parallel heads for the face and edge roles. Residual blocks.
//!
//! Without the edge stream (the paper's ablation) edges get no rounds and faces see no edges;
//! edge roles are then read from the edge's projection and its faces' final states.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use burn::tensor::activation::relu;

use super::batch::DeviceBatch;
use crate::graph::{EDGE_DIM, FACE_DIM};

/// A two-layer perceptron with a ReLU between.
#[derive(Module, Debug)]
pub struct Mlp {
    pub(super) l1: Linear,
    pub(super) l2: Linear,
}

impl Mlp {
    pub fn new(d_in: usize, d_hidden: usize, d_out: usize, dev: &Device) -> Mlp {
        Mlp { l1: LinearConfig::new(d_in, d_hidden).init(dev), l2: LinearConfig::new(d_hidden, d_out).init(dev) }
    }

    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.l2.forward(relu(self.l1.forward(x)))
    }
}

#[derive(Module, Debug)]
pub struct Round {
    pub(super) edge: Mlp,
    pub(super) face: Mlp,
    pub(super) global: Mlp,
}

/// The encoder's shape, stored beside its weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Arch {
    pub hidden: usize,
    pub rounds: usize,
    pub edge_stream: bool,
    pub face_roles: usize,
    pub edge_roles: usize,
}

#[derive(Module, Debug)]
pub struct Encoder {
    pub(super) phi_f: Mlp,
    pub(super) phi_e: Mlp,
    pub(super) phi_g: Mlp,
    pub(super) rounds: Vec<Round>,
    pub(super) head_f: Mlp,
    pub(super) head_e: Mlp,
}

/// Mean of `values` (rows) gathered by `src` and scattered to `dst` out of `n` rows.
fn mean_agg(values: Tensor<2>, src: &Tensor<1, Int>, dst: &Tensor<1, Int>, n: usize, inv_deg: &Tensor<2>) -> Tensor<2> {
    let [_, h] = values.dims();
    let dev = values.device();
    Tensor::<2>::zeros([n, h], &dev).select_assign(0, dst.clone(), values.select(0, src.clone()), IndexingUpdateOp::Add)
        * inv_deg.clone()
}

/// Mean of rows per graph.
fn pool(values: Tensor<2>, graph: &Tensor<1, Int>, n_graphs: usize, inv_count: &Tensor<2>) -> Tensor<2> {
    let [_, h] = values.dims();
    let dev = values.device();
    Tensor::<2>::zeros([n_graphs, h], &dev).select_assign(0, graph.clone(), values, IndexingUpdateOp::Add)
        * inv_count.clone()
}

impl Encoder {
    pub fn new(arch: Arch, dev: &Device) -> Encoder {
        let h = arch.hidden;
        let rounds = (0..arch.rounds)
            .map(|_| Round {
                edge: Mlp::new(3 * h + EDGE_DIM, h, h, dev),
                face: Mlp::new(4 * h + FACE_DIM, h, h, dev),
                global: Mlp::new(3 * h, h, h, dev),
            })
            .collect();
        Encoder {
            phi_f: Mlp::new(FACE_DIM, h, h, dev),
            phi_e: Mlp::new(EDGE_DIM, h, h, dev),
            phi_g: Mlp::new(2 * h + 3, h, h, dev),
            rounds,
            head_f: Mlp::new(h, h, arch.face_roles, dev),
            head_e: Mlp::new(2 * h, h, arch.edge_roles, dev),
        }
    }

    /// Role logits for every face and every edge of the batch.
    pub fn forward(&self, b: &DeviceBatch, edge_stream: bool) -> (Tensor<2>, Tensor<2>) {
        let mut hf = self.phi_f.forward(b.x_f.clone());
        let mut he = self.phi_e.forward(b.x_e.clone());
        let mf = pool(hf.clone(), &b.face_graph, b.n_graphs, &b.inv_faces_per_graph);
        let me = pool(he.clone(), &b.edge_graph, b.n_graphs, &b.inv_edges_per_graph);
        let mut g = self.phi_g.forward(Tensor::cat(vec![mf, me, b.bbox.clone()], 1));
        for r in &self.rounds {
            if edge_stream {
                let from_faces = mean_agg(hf.clone(), &b.inc_f, &b.inc_e, b.n_edges, &b.inv_deg_e);
                let ge = g.clone().select(0, b.edge_graph.clone());
                he = he.clone() + r.edge.forward(Tensor::cat(vec![he, from_faces, b.x_e.clone(), ge], 1));
            }
            let from_edges = if edge_stream {
                mean_agg(he.clone(), &b.inc_e, &b.inc_f, b.n_faces, &b.inv_deg_f_inc)
            } else {
                Tensor::<2>::zeros(hf.dims(), &hf.device())
            };
            let from_faces = mean_agg(hf.clone(), &b.adj_b, &b.adj_a, b.n_faces, &b.inv_deg_f_adj);
            let gf = g.clone().select(0, b.face_graph.clone());
            hf = hf.clone() + r.face.forward(Tensor::cat(vec![hf, from_edges, from_faces, b.x_f.clone(), gf], 1));
            let pf = pool(hf.clone(), &b.face_graph, b.n_graphs, &b.inv_faces_per_graph);
            let pe = pool(he.clone(), &b.edge_graph, b.n_graphs, &b.inv_edges_per_graph);
            g = g.clone() + r.global.forward(Tensor::cat(vec![g, pf, pe], 1));
        }
        let faces_of_edge = mean_agg(hf.clone(), &b.inc_f, &b.inc_e, b.n_edges, &b.inv_deg_e);
        let logits_f = self.head_f.forward(hf);
        let logits_e = self.head_e.forward(Tensor::cat(vec![he, faces_of_edge], 1));
        (logits_f, logits_e)
    }
}

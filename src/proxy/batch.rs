//! Batches of graphs as one disjoint union (index offsets), on the CPU side; `to_device` makes
//! the tensors the encoder reads. Degrees are precomputed so aggregation is a mean.

use burn::prelude::*;

use crate::graph::{EDGE_DIM, FACE_DIM, Graph};

/// Bounding-box sizes are fed to the global block in units of this many metres.
pub const BBOX_UNIT: f32 = 50.0;

#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub n_faces: usize,
    pub n_edges: usize,
    pub n_graphs: usize,
    pub x_f: Vec<f32>,
    pub x_e: Vec<f32>,
    /// Incidence (face, edge) pairs.
    pub inc_f: Vec<i64>,
    pub inc_e: Vec<i64>,
    /// Adjacency, both directions (a → b and b → a).
    pub adj_a: Vec<i64>,
    pub adj_b: Vec<i64>,
    pub face_graph: Vec<i64>,
    pub edge_graph: Vec<i64>,
    pub bbox: Vec<f32>,
    /// Labels (role indices), when training or evaluating.
    pub y_f: Vec<i64>,
    pub y_e: Vec<i64>,
}

impl Batch {
    /// The union of `graphs`, with labels when given (one label vector per graph).
    pub fn new(graphs: &[&Graph], labels: Option<&[(&[i64], &[i64])]>) -> Batch {
        let mut b = Batch { n_graphs: graphs.len(), ..Default::default() };
        for (gi, g) in graphs.iter().enumerate() {
            let (fo, eo) = (b.n_faces as i64, b.n_edges as i64);
            b.x_f.extend(g.x_f.iter().flatten());
            b.x_e.extend(g.x_e.iter().flatten());
            for [f, e] in &g.incidence {
                b.inc_f.push(fo + *f as i64);
                b.inc_e.push(eo + *e as i64);
            }
            for [x, y] in &g.adjacency {
                b.adj_a.extend([fo + *x as i64, fo + *y as i64]);
                b.adj_b.extend([fo + *y as i64, fo + *x as i64]);
            }
            b.face_graph.extend(std::iter::repeat_n(gi as i64, g.x_f.len()));
            b.edge_graph.extend(std::iter::repeat_n(gi as i64, g.x_e.len()));
            let size = g.bbox_max - g.bbox_min;
            b.bbox.extend([size.x as f32 / BBOX_UNIT, size.y as f32 / BBOX_UNIT, size.z as f32 / BBOX_UNIT]);
            if let Some(l) = labels {
                b.y_f.extend_from_slice(l[gi].0);
                b.y_e.extend_from_slice(l[gi].1);
            }
            b.n_faces += g.x_f.len();
            b.n_edges += g.x_e.len();
        }
        b
    }

    pub fn to_device(&self, dev: &Device) -> DeviceBatch {
        let ints = |v: &[i64]| Tensor::<1, Int>::from_data(TensorData::new(v.to_vec(), [v.len()]), dev);
        let inv = |idx: &[i64], n: usize| {
            let mut d = vec![0f32; n];
            for &i in idx {
                d[i as usize] += 1.0;
            }
            let v: Vec<f32> = d.iter().map(|&x| if x > 0.0 { 1.0 / x } else { 0.0 }).collect();
            Tensor::<2>::from_data(TensorData::new(v, [n, 1]), dev)
        };
        DeviceBatch {
            n_faces: self.n_faces,
            n_edges: self.n_edges,
            n_graphs: self.n_graphs,
            x_f: Tensor::from_data(TensorData::new(self.x_f.clone(), [self.n_faces, FACE_DIM]), dev),
            x_e: Tensor::from_data(TensorData::new(self.x_e.clone(), [self.n_edges, EDGE_DIM]), dev),
            inc_f: ints(&self.inc_f),
            inc_e: ints(&self.inc_e),
            adj_a: ints(&self.adj_a),
            adj_b: ints(&self.adj_b),
            face_graph: ints(&self.face_graph),
            edge_graph: ints(&self.edge_graph),
            inv_deg_e: inv(&self.inc_e, self.n_edges),
            inv_deg_f_inc: inv(&self.inc_f, self.n_faces),
            inv_deg_f_adj: inv(&self.adj_a, self.n_faces),
            inv_faces_per_graph: inv(&self.face_graph, self.n_graphs),
            inv_edges_per_graph: inv(&self.edge_graph, self.n_graphs),
            bbox: Tensor::from_data(TensorData::new(self.bbox.clone(), [self.n_graphs, 3]), dev),
        }
    }
}

/// A batch's tensors on a device.
pub struct DeviceBatch {
    pub n_faces: usize,
    pub n_edges: usize,
    pub n_graphs: usize,
    pub x_f: Tensor<2>,
    pub x_e: Tensor<2>,
    pub inc_f: Tensor<1, Int>,
    pub inc_e: Tensor<1, Int>,
    pub adj_a: Tensor<1, Int>,
    pub adj_b: Tensor<1, Int>,
    pub face_graph: Tensor<1, Int>,
    pub edge_graph: Tensor<1, Int>,
    pub inv_deg_e: Tensor<2>,
    pub inv_deg_f_inc: Tensor<2>,
    pub inv_deg_f_adj: Tensor<2>,
    pub inv_faces_per_graph: Tensor<2>,
    pub inv_edges_per_graph: Tensor<2>,
    pub bbox: Tensor<2>,
}

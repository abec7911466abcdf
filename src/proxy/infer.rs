//! The encoder's forward pass for prediction, on plain `f32` rows: the same network as
//! [`super::model::Encoder`] (its weights are copied out of it once, when a model is loaded), for
//! the one thing every save and every batch building pays for.
//!
//! Why not burn's forward: on a 150-face building the tensors are small (a few hundred rows of
//! 96), and burn's forward spends most of its time outside the arithmetic, copying inputs into
//! concatenations, cloning states, scattering through `select_assign` one tensor at a time. Here
//! the first layer of every block takes its input in pieces, one matrix product per piece into
//! one accumulator (no concatenation), the products go straight to `gemm` (the same kernels burn
//! uses), and the mean aggregations are plain loops. Because a linear map commutes with a mean, a
//! piece gathered from the faces to the (more numerous) edges is multiplied first, on the face
//! rows, and gathered after; a per-building piece (the global state) is multiplied once per
//! building and added to its rows. The results differ from burn's only by the order of float
//! additions (tested to 1e-5 in the probabilities).

use burn::nn::Linear;

use super::batch::Batch;
use super::model::{Encoder, Mlp};
use crate::graph::{EDGE_DIM, FACE_DIM};

/// One linear layer: `weight` is `d_in × d_out`, row-major (burn's row layout).
#[derive(Debug, Clone)]
struct Dense {
    weight: Vec<f32>,
    bias: Vec<f32>,
    d_in: usize,
    d_out: usize,
}

impl Dense {
    /// `None` where the weights are not `f32` of the shape they say.
    fn of(l: &Linear) -> Option<Dense> {
        let w = l.weight.val();
        let [d_in, d_out] = w.dims();
        let weight = w.into_data().try_to_vec::<f32>().ok()?;
        let bias = match &l.bias {
            Some(b) => b.val().into_data().try_to_vec::<f32>().ok()?,
            None => vec![0.0; d_out],
        };
        (weight.len() == d_in * d_out && bias.len() == d_out).then_some(Dense { weight, bias, d_in, d_out })
    }

    /// Rows `r0..r0 + k` of the weight: the part of the layer that reads input columns `r0..r0 + k`.
    fn rows(&self, r0: usize, k: usize) -> &[f32] {
        &self.weight[r0 * self.d_out..(r0 + k) * self.d_out]
    }

    /// `m` rows of the bias, the start of an accumulator.
    fn bias_rows(&self, m: usize) -> Vec<f32> {
        let mut out = Vec::with_capacity(m * self.d_out);
        for _ in 0..m {
            out.extend_from_slice(&self.bias);
        }
        out
    }

    /// `x · W + b` for `m` rows of `x`.
    fn forward(&self, x: &[f32], m: usize) -> Vec<f32> {
        let mut out = self.bias_rows(m);
        matmul_acc(&mut out, x, self.rows(0, self.d_in), m, self.d_in, self.d_out);
        out
    }
}

/// `dst (m × n) += a (m × k) · w (k × n)`, all row-major and contiguous. A large product is cut
/// into blocks of rows, one per thread of the pool: every row is computed as it would be alone
/// (the same kernel, the same order of additions), so the result does not depend on the threads.
fn matmul_acc(dst: &mut [f32], a: &[f32], w: &[f32], m: usize, k: usize, n: usize) {
    assert!(dst.len() == m * n && a.len() == m * k && w.len() == k * n, "matmul shapes");
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    let threads = rayon::current_num_threads();
    if threads < 2 || m * n * k < PARALLEL_MIN || m < 2 * ROW_BLOCK {
        return matmul_rows(dst, a, w, m, k, n);
    }
    use rayon::prelude::*;
    let rows = m.div_ceil(threads).div_ceil(ROW_BLOCK) * ROW_BLOCK;
    dst.par_chunks_mut(rows * n).zip(a.par_chunks(rows * k)).for_each(|(d, x)| {
        matmul_rows(d, x, w, d.len() / n, k, n);
    });
}

/// Products of at least this many multiply-adds (a union of a few thousand rows) are shared
/// among the pool's threads. On a 150-face building (≈ 5 M for its largest product) the split
/// did not pay on 2 cores (`bench`: 6.5–7.7 ms split against 4.2–6.4 ms on one thread), and a
/// batch's workers already keep the cores busy.
const PARALLEL_MIN: usize = 1 << 24;
/// Row blocks are multiples of this (the kernels' row tile).
const ROW_BLOCK: usize = 16;

/// [`matmul_acc`] on the calling thread.
fn matmul_rows(dst: &mut [f32], a: &[f32], w: &[f32], m: usize, k: usize, n: usize) {
    assert!(dst.len() == m * n && a.len() == m * k && w.len() == k * n, "matmul shapes");
    if m == 0 {
        return;
    }
    // SAFETY: the three buffers hold exactly the m × n, m × k and k × n row-major matrices the
    // strides describe (asserted above), and `dst` does not alias the inputs (it is `&mut`).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            true,
            a.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            1,
            n as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

fn relu(x: &mut [f32]) {
    for v in x {
        *v = v.max(0.0);
    }
}

/// A two-layer perceptron whose first layer reads its input as consecutive column pieces.
#[derive(Debug, Clone)]
struct Perceptron {
    l1: Dense,
    l2: Dense,
}

impl Perceptron {
    fn of(m: &Mlp) -> Option<Perceptron> {
        let (l1, l2) = (Dense::of(&m.l1)?, Dense::of(&m.l2)?);
        (l1.d_out == l2.d_in).then_some(Perceptron { l1, l2 })
    }

    fn forward(&self, x: &[f32], m: usize) -> Vec<f32> {
        let mut hidden = self.l1.forward(x, m);
        relu(&mut hidden);
        self.l2.forward(&hidden, m)
    }

    /// Adds input piece `x` (`m × k`, the columns `c0..c0 + k` of the concatenated input) to the
    /// first layer's accumulator `acc`.
    fn piece(&self, acc: &mut [f32], x: &[f32], m: usize, c0: usize, k: usize) {
        matmul_acc(acc, x, self.l1.rows(c0, k), m, k, self.l1.d_out);
    }

    /// The columns `c0..c0 + k` of the first layer applied to `x` alone (no bias).
    fn piece_alone(&self, x: &[f32], m: usize, c0: usize, k: usize) -> Vec<f32> {
        let mut out = vec![0.0; m * self.l1.d_out];
        self.piece(&mut out, x, m, c0, k);
        out
    }

    /// The rest of the perceptron once its first layer's accumulator is complete.
    fn finish(&self, mut acc: Vec<f32>, m: usize) -> Vec<f32> {
        relu(&mut acc);
        self.l2.forward(&acc, m)
    }
}

/// Index pairs of one aggregation: `values[src[i]]` goes to row `dst[i]`, each destination row
/// divided by its number of pairs.
#[derive(Debug, Default)]
struct Gather {
    src: Vec<usize>,
    dst: Vec<usize>,
    inv: Vec<f32>,
}

impl Gather {
    fn new(src: &[i64], dst: &[i64], n: usize) -> Gather {
        let src: Vec<usize> = src.iter().map(|&i| i as usize).collect();
        let dst: Vec<usize> = dst.iter().map(|&i| i as usize).collect();
        let mut inv = vec![0f32; n];
        for &d in &dst {
            inv[d] += 1.0;
        }
        for v in &mut inv {
            *v = if *v > 0.0 { 1.0 / *v } else { 0.0 };
        }
        Gather { src, dst, inv }
    }

    /// The mean of `values` (rows of `h`) per destination row.
    fn mean(&self, values: &[f32], h: usize) -> Vec<f32> {
        let mut out = vec![0f32; self.inv.len() * h];
        for (&s, &d) in self.src.iter().zip(&self.dst) {
            let (from, to) = (&values[s * h..(s + 1) * h], &mut out[d * h..(d + 1) * h]);
            for (t, f) in to.iter_mut().zip(from) {
                *t += f;
            }
        }
        for (row, &w) in out.chunks_exact_mut(h.max(1)).zip(&self.inv) {
            for v in row {
                *v *= w;
            }
        }
        out
    }

    /// `acc += mean(values)`.
    fn add_mean(&self, acc: &mut [f32], values: &[f32], h: usize) {
        for (a, m) in acc.iter_mut().zip(self.mean(values, h)) {
            *a += m;
        }
    }
}

/// Adds row `rows[owner[i]]` of a per-building matrix to row `i` of `acc`.
fn add_per_building(acc: &mut [f32], rows: &[f32], owner: &[usize], h: usize) {
    for (row, &g) in acc.chunks_exact_mut(h.max(1)).zip(owner) {
        for (a, v) in row.iter_mut().zip(&rows[g * h..(g + 1) * h]) {
            *a += v;
        }
    }
}

#[derive(Debug, Clone)]
struct RoundWeights {
    edge: Perceptron,
    face: Perceptron,
    global: Perceptron,
}

/// The encoder's weights as plain rows, ready to predict.
#[derive(Debug, Clone)]
pub struct Inference {
    hidden: usize,
    edge_stream: bool,
    phi_f: Perceptron,
    phi_e: Perceptron,
    phi_g: Perceptron,
    rounds: Vec<RoundWeights>,
    head_f: Perceptron,
    head_e: Perceptron,
}

/// Face and edge logits of a batch, row-major (`n_faces × face roles`, `n_edges × edge roles`).
pub struct Logits {
    pub face: Vec<f32>,
    pub edge: Vec<f32>,
}

impl Inference {
    /// The plain forward of `encoder`; `None` where its weights are not plain `f32` rows of the
    /// shapes the architecture says (the caller then predicts through burn).
    pub fn of(encoder: &Encoder, hidden: usize, edge_stream: bool) -> Option<Inference> {
        let rounds = encoder
            .rounds
            .iter()
            .map(|r| {
                Some(RoundWeights {
                    edge: Perceptron::of(&r.edge)?,
                    face: Perceptron::of(&r.face)?,
                    global: Perceptron::of(&r.global)?,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        let inf = Inference {
            hidden,
            edge_stream,
            phi_f: Perceptron::of(&encoder.phi_f)?,
            phi_e: Perceptron::of(&encoder.phi_e)?,
            phi_g: Perceptron::of(&encoder.phi_g)?,
            rounds,
            head_f: Perceptron::of(&encoder.head_f)?,
            head_e: Perceptron::of(&encoder.head_e)?,
        };
        let h = hidden;
        let shapes_fit = inf.phi_f.l1.d_in == FACE_DIM
            && inf.phi_e.l1.d_in == EDGE_DIM
            && inf.phi_g.l1.d_in == 2 * h + 3
            && [&inf.phi_f, &inf.phi_e, &inf.phi_g].iter().all(|p| p.l2.d_out == h)
            && inf.rounds.iter().all(|r| {
                r.edge.l1.d_in == 3 * h + EDGE_DIM
                    && r.face.l1.d_in == 4 * h + FACE_DIM
                    && r.global.l1.d_in == 3 * h
                    && [&r.edge, &r.face, &r.global].iter().all(|p| p.l1.d_out == h && p.l2.d_out == h)
            })
            && inf.head_f.l1.d_in == h
            && inf.head_e.l1.d_in == 2 * h
            && inf.head_e.l1.d_out == h;
        shapes_fit.then_some(inf)
    }

    /// Face and edge role logits for every face and edge of `b` (the forward of
    /// [`Encoder::forward`]).
    pub fn forward(&self, b: &Batch) -> Logits {
        let h = self.hidden;
        let (nf, ne, ng) = (b.n_faces, b.n_edges, b.n_graphs);
        let face_graph: Vec<usize> = b.face_graph.iter().map(|&g| g as usize).collect();
        let edge_graph: Vec<usize> = b.edge_graph.iter().map(|&g| g as usize).collect();
        let pool_f = Gather::new(&(0..nf as i64).collect::<Vec<_>>(), &b.face_graph, ng);
        let pool_e = Gather::new(&(0..ne as i64).collect::<Vec<_>>(), &b.edge_graph, ng);
        let faces_to_edges = Gather::new(&b.inc_f, &b.inc_e, ne);
        let edges_to_faces = Gather::new(&b.inc_e, &b.inc_f, nf);
        let faces_to_faces = Gather::new(&b.adj_b, &b.adj_a, nf);

        let mut hf = self.phi_f.forward(&b.x_f, nf);
        let mut he = self.phi_e.forward(&b.x_e, ne);
        let mut g = {
            let (mf, me) = (pool_f.mean(&hf, h), pool_e.mean(&he, h));
            let mut input = Vec::with_capacity(ng * (2 * h + 3));
            for i in 0..ng {
                input.extend_from_slice(&mf[i * h..(i + 1) * h]);
                input.extend_from_slice(&me[i * h..(i + 1) * h]);
                input.extend_from_slice(&b.bbox[i * 3..i * 3 + 3]);
            }
            self.phi_g.forward(&input, ng)
        };
        for r in &self.rounds {
            if self.edge_stream {
                // he += edge(he ‖ mean of its faces ‖ x_e ‖ g)
                let p = &r.edge;
                let mut acc = p.l1.bias_rows(ne);
                p.piece(&mut acc, &he, ne, 0, h);
                faces_to_edges.add_mean(&mut acc, &p.piece_alone(&hf, nf, h, h), h);
                p.piece(&mut acc, &b.x_e, ne, 2 * h, EDGE_DIM);
                add_per_building(&mut acc, &p.piece_alone(&g, ng, 2 * h + EDGE_DIM, h), &edge_graph, h);
                for (x, d) in he.iter_mut().zip(p.finish(acc, ne)) {
                    *x += d;
                }
            }
            // hf += face(hf ‖ mean of its edges ‖ mean of its neighbours ‖ x_f ‖ g)
            let p = &r.face;
            let mut acc = p.l1.bias_rows(nf);
            p.piece(&mut acc, &hf, nf, 0, h);
            if self.edge_stream {
                p.piece(&mut acc, &edges_to_faces.mean(&he, h), nf, h, h);
            }
            p.piece(&mut acc, &faces_to_faces.mean(&hf, h), nf, 2 * h, h);
            p.piece(&mut acc, &b.x_f, nf, 3 * h, FACE_DIM);
            add_per_building(&mut acc, &p.piece_alone(&g, ng, 3 * h + FACE_DIM, h), &face_graph, h);
            for (x, d) in hf.iter_mut().zip(p.finish(acc, nf)) {
                *x += d;
            }
            // g += global(g ‖ mean face ‖ mean edge)
            let (pf, pe) = (pool_f.mean(&hf, h), pool_e.mean(&he, h));
            let mut input = Vec::with_capacity(ng * 3 * h);
            for i in 0..ng {
                input.extend_from_slice(&g[i * h..(i + 1) * h]);
                input.extend_from_slice(&pf[i * h..(i + 1) * h]);
                input.extend_from_slice(&pe[i * h..(i + 1) * h]);
            }
            for (x, d) in g.iter_mut().zip(r.global.forward(&input, ng)) {
                *x += d;
            }
        }
        let face = self.head_f.forward(&hf, nf);
        let p = &self.head_e;
        let mut acc = p.l1.bias_rows(ne);
        p.piece(&mut acc, &he, ne, 0, h);
        faces_to_edges.add_mean(&mut acc, &p.piece_alone(&hf, nf, h, h), h);
        let edge = p.finish(acc, ne);
        Logits { face, edge }
    }
}

/// Row-wise softmax of `rows × n` logits, as burn computes it (shifted by the row's maximum).
pub fn softmax_rows(logits: &[f32], n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(logits.len());
    for row in logits.chunks_exact(n.max(1)) {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let start = out.len();
        out.extend(row.iter().map(|&x| (x - max).exp()));
        let sum: f32 = out[start..].iter().sum();
        for v in &mut out[start..] {
            *v /= sum;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph;
    use crate::proxy::bench::generated_shell;
    use crate::proxy::model::Arch;
    use burn::prelude::*;

    fn batch_of(indices: &[usize]) -> Batch {
        let graphs: Vec<graph::Graph> =
            indices.iter().filter_map(|&i| generated_shell(i)).map(|s| graph::build(&s)).collect();
        let refs: Vec<&graph::Graph> = graphs.iter().collect();
        Batch::new(&refs, None)
    }

    fn burn_logits(enc: &Encoder, b: &Batch, edge_stream: bool) -> (Vec<f32>, Vec<f32>) {
        let (lf, le) = enc.forward(&b.to_device(&Device::flex()), edge_stream);
        (lf.into_data().try_to_vec::<f32>().unwrap(), le.into_data().try_to_vec::<f32>().unwrap())
    }

    /// The shipped model and its plain forward.
    fn shipped() -> (super::super::Model, Inference) {
        let roles = crate::roles::RoleTable::shipped();
        let model = super::super::Model::shipped(&roles, super::super::Backend::Flex).unwrap();
        let arch = model.meta.arch;
        let inf = Inference::of(model.encoder(), arch.hidden, arch.edge_stream).unwrap();
        (model, inf)
    }

    fn max_diff(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
    }

    #[test]
    fn the_plain_forward_gives_burns_probabilities() {
        let (model, inf) = shipped();
        let arch = model.meta.arch;
        let b = batch_of(&[0, 3, 7, 89]);
        assert!(b.n_faces > 200, "a real batch");
        let (lf, le) = burn_logits(model.encoder(), &b, arch.edge_stream);
        let ours = inf.forward(&b);
        assert!(max_diff(&softmax_rows(&ours.face, arch.face_roles), &softmax_rows(&lf, arch.face_roles)) < 1e-5);
        assert!(max_diff(&softmax_rows(&ours.edge, arch.edge_roles), &softmax_rows(&le, arch.edge_roles)) < 1e-5);
        assert!(max_diff(&ours.face, &lf) < 1e-3, "logits agree too");
    }

    #[test]
    fn the_same_bits_on_one_thread_and_on_several() {
        let (_, inf) = shipped();
        let b = batch_of(&(0..16).collect::<Vec<_>>());
        let many = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| inf.forward(&b));
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| inf.forward(&b));
        assert_eq!(many.face, one.face);
        assert_eq!(many.edge, one.edge);
    }

    #[test]
    fn without_the_edge_stream_too() {
        let dev = Device::flex();
        let arch = Arch { hidden: 16, rounds: 2, edge_stream: false, face_roles: 5, edge_roles: 4 };
        let enc = Encoder::new(arch, &dev);
        let inf = Inference::of(&enc, arch.hidden, arch.edge_stream).unwrap();
        let b = batch_of(&[1, 2]);
        let (lf, le) = burn_logits(&enc, &b, false);
        let ours = inf.forward(&b);
        assert!(max_diff(&ours.face, &lf) < 1e-4);
        assert!(max_diff(&ours.edge, &le) < 1e-4);
    }

    #[test]
    fn softmax_rows_sum_to_one_and_survive_large_logits() {
        let p = softmax_rows(&[1000.0, 0.0, -1000.0, 1.0, 1.0, 1.0], 3);
        assert!((p[0] - 1.0).abs() < 1e-6 && p[2] == 0.0);
        assert!((p[3] - 1.0 / 3.0).abs() < 1e-6);
    }
}

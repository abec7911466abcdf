//! The encoder's forward pass for prediction, on plain `f32` rows: the same network as
//! [`super::model::Encoder`] (its weights are copied out of it once, when a model is loaded), for
//! the one thing every save and every batch building pays for.
//!
//! Why not burn's forward: on a 150-face building the tensors are small (a few hundred rows of
//! 96), and burn's forward spends most of its time outside the arithmetic, copying inputs into
//! concatenations, cloning states, scattering through `select_assign` one tensor at a time. Here
//! the products go straight to a matrix kernel ([`super::matmul`]) and the mean aggregations are
//! plain loops. Because a linear map commutes with a mean, a piece gathered from the faces to the
//! (more numerous) edges is multiplied first, on the face rows, and gathered after; a per-building
//! piece (the global state) is multiplied once per building and added to its rows; the rest of a
//! block's input is laid side by side, a row block at a time, and multiplied at once. The faces' piece that the next reader of the faces
//! takes (the next round's edge update, or the edge head) is multiplied with each block of new
//! face rows, inside the face update, so it is no stage of its own; the embeddings of faces and
//! edges, and the two heads, run side by side (`rayon::join`). The results differ from burn's only
//! by the order of float additions (tested to 1e-5 in the probabilities), and not at all with
//! the thread count.

use burn::nn::Linear;

use super::batch::Batch;
use super::matmul::{Kernel, matmul_acc_with};
use super::model::{Encoder, Mlp};
use crate::graph::{EDGE_DIM, FACE_DIM};

/// One linear layer: `weight` is `d_in × d_out`, row-major (burn's row layout).
#[derive(Debug, Clone)]
struct Dense {
    weight: Vec<f32>,
    bias: Vec<f32>,
    d_in: usize,
    d_out: usize,
    /// The matrix kernel its products run on (every kernel gives the same bits).
    kernel: Kernel,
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
        (weight.len() == d_in * d_out && bias.len() == d_out).then_some(Dense {
            weight,
            bias,
            d_in,
            d_out,
            kernel: Kernel::selected(),
        })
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
        matmul_acc_with(self.kernel, &mut out, x, self.rows(0, self.d_in), (m, self.d_in, self.d_out));
        out
    }
}

/// A stage (every row of one layer's output, or of one block's update) with at least this many
/// multiply-adds is cut into blocks of rows over the pool's threads. On a building of 460 edges
/// the edge and face updates of a round (8–18 M) are; a shed's stages run on the calling thread.
/// Splitting every matrix product instead of every stage (one join per product, ~40 a building)
/// did not pay.
const PARALLEL_MIN: usize = 1 << 22;
/// Row blocks are multiples of this (the kernels' row tile).
const ROW_BLOCK: usize = 16;

/// Fills `out` (rows of `width` values) block by block: `f(r0, block)` computes rows `r0..` of
/// the block. The blocks go to the pool's threads where the stage's work (`macs`) pays for it:
/// four blocks a thread (at least 32 rows each), so that where a neighbour on a shared machine
/// slows one thread the others take its blocks instead of waiting for it. `bench`, b00153, the
/// forward on 2 threads against 1: 1.38–1.55 ms against 2.20–2.34 ms on a quiet machine (one block
/// a thread: 1.50–1.62 ms), and even, 2.15–2.24 ms against 2.09–2.21 ms, with another process busy
/// on one of the two cores (one block a thread: 2.21–2.37 ms).
/// Every row is computed as it would be alone (the same kernels, the same order of additions),
/// so the result does not depend on the threads. A batch's workers each run in a one-thread pool,
/// so its buildings are not cut.
fn row_blocks(out: &mut [f32], width: usize, macs: usize, f: impl Fn(usize, &mut [f32]) + Sync) {
    let m = out.len() / width.max(1);
    let threads = rayon::current_num_threads();
    if threads < 2 || macs < PARALLEL_MIN || m < 2 * ROW_BLOCK {
        return f(0, out);
    }
    use rayon::prelude::*;
    let rows = m.div_ceil(4 * threads).div_ceil(ROW_BLOCK).max(2) * ROW_BLOCK;
    out.par_chunks_mut(rows * width).enumerate().for_each(|(i, block)| f(i * rows, block));
}

/// [`row_blocks`] over two outputs cut at the same rows: `f(r0, block, side)` computes rows
/// `r0..` of both (`side` holds `side_width` values a row; with 0 it is empty).
fn row_blocks_pair(
    out: &mut [f32],
    width: usize,
    side: &mut [f32],
    side_width: usize,
    macs: usize,
    f: impl Fn(usize, &mut [f32], &mut [f32]) + Sync,
) {
    if side_width == 0 {
        return row_blocks(out, width, macs, |r0, block| f(r0, block, &mut []));
    }
    let m = out.len() / width.max(1);
    let threads = rayon::current_num_threads();
    if threads < 2 || macs < PARALLEL_MIN || m < 2 * ROW_BLOCK {
        return f(0, out, side);
    }
    use rayon::prelude::*;
    let rows = m.div_ceil(4 * threads).div_ceil(ROW_BLOCK).max(2) * ROW_BLOCK;
    out.par_chunks_mut(rows * width)
        .zip(side.par_chunks_mut(rows * side_width))
        .enumerate()
        .for_each(|(i, (block, s))| f(i * rows, block, s));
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

    /// The perceptron on `m` rows of `x`.
    fn forward(&self, x: &[f32], m: usize) -> Vec<f32> {
        let (d_in, d_out) = (self.l1.d_in, self.l2.d_out);
        let mut out = vec![0f32; m * d_out];
        row_blocks(&mut out, d_out, m * (d_in + d_out) * self.l1.d_out, |r0, block| {
            let rows = block.len() / d_out.max(1);
            block.copy_from_slice(&self.finish(self.l1.forward(&x[r0 * d_in..(r0 + rows) * d_in], rows), rows));
        });
        out
    }

    /// Adds input piece `x` (`m × k`, the columns `c0..c0 + k` of the concatenated input) to the
    /// first layer's accumulator `acc`.
    fn piece(&self, acc: &mut [f32], x: &[f32], m: usize, c0: usize, k: usize) {
        matmul_acc_with(self.l1.kernel, acc, x, self.l1.rows(c0, k), (m, k, self.l1.d_out));
    }

    /// The columns `c0..c0 + k` of the first layer applied to the `m` rows of `x` alone (no bias).
    fn piece_alone(&self, x: &[f32], m: usize, c0: usize, k: usize) -> Vec<f32> {
        let n = self.l1.d_out;
        let mut out = vec![0.0; m * n];
        row_blocks(&mut out, n, m * k * n, |r0, block| {
            let rows = block.len() / n.max(1);
            self.piece(block, &x[r0 * k..(r0 + rows) * k], rows, c0, k);
        });
        out
    }

    /// `out += ` the rest of the perceptron once its first layer's accumulator `acc` (`m` rows)
    /// is complete: the second layer's bias first, then its product accumulated in place.
    fn finish_add(&self, out: &mut [f32], acc: &mut [f32], m: usize) {
        relu(acc);
        for row in out.chunks_exact_mut(self.l2.d_out.max(1)) {
            for (v, b) in row.iter_mut().zip(&self.l2.bias) {
                *v += b;
            }
        }
        matmul_acc_with(self.l2.kernel, out, acc, self.l2.rows(0, self.l2.d_in), (m, self.l2.d_in, self.l2.d_out));
    }

    /// The rest of the perceptron once its first layer's accumulator is complete.
    fn finish(&self, mut acc: Vec<f32>, m: usize) -> Vec<f32> {
        relu(&mut acc);
        self.l2.forward(&acc, m)
    }
}

/// One aggregation: the mean of some source rows per destination row, the sources of every
/// destination listed together (in the order of the pairs it was made from, so the sums add in
/// the same order however the destination rows are split).
#[derive(Debug, Default)]
struct Gather {
    /// Destination `d`'s sources are `src[start[d]..start[d + 1]]`.
    start: Vec<usize>,
    src: Vec<usize>,
    inv: Vec<f32>,
}

impl Gather {
    /// From pairs `(src[i], dst[i])` into `n` destination rows.
    fn new(src: &[i64], dst: &[i64], n: usize) -> Gather {
        let mut start = vec![0usize; n + 1];
        for &d in dst {
            start[d as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0usize; src.len()];
        for (&s, &d) in src.iter().zip(dst) {
            let slot = &mut fill[d as usize];
            sorted[*slot] = s as usize;
            *slot += 1;
        }
        let inv = start
            .windows(2)
            .map(|w| {
                let c = (w[1] - w[0]) as f32;
                if c > 0.0 { 1.0 / c } else { 0.0 }
            })
            .collect();
        Gather { start, src: sorted, inv }
    }

    /// The pooling of rows into the groups `group[i]` says (`n` groups).
    fn pool(group: &[i64], n: usize) -> Gather {
        Gather::new(&(0..group.len() as i64).collect::<Vec<_>>(), group, n)
    }

    /// Writes the mean of `values` (rows of `h`) for destination rows `d0..d0 + rows` into
    /// `out`, row `i` at `out[i * stride..i * stride + h]` (so straight into a column piece of a
    /// wider input); with `add`, adds the mean to what is there instead.
    #[allow(clippy::too_many_arguments)]
    fn mean_into(&self, out: &mut [f32], stride: usize, rows: usize, values: &[f32], h: usize, d0: usize, add: bool) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { self.mean_into_avx512(out, stride, rows, values, h, d0, add) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.mean_into_avx2(out, stride, rows, values, h, d0, add) };
        }
        self.mean_rows(out, stride, rows, values, h, d0, add)
    }

    /// [`Gather::mean_into`] compiled for AVX2: the same additions in the same order (no fused
    /// operations), so the same bits as on a CPU without it, in fewer instructions.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn mean_into_avx2(
        &self,
        out: &mut [f32],
        stride: usize,
        rows: usize,
        values: &[f32],
        h: usize,
        d0: usize,
        add: bool,
    ) {
        self.mean_rows(out, stride, rows, values, h, d0, add)
    }

    /// The same, compiled for AVX-512 (the same additions again).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn mean_into_avx512(
        &self,
        out: &mut [f32],
        stride: usize,
        rows: usize,
        values: &[f32],
        h: usize,
        d0: usize,
        add: bool,
    ) {
        self.mean_rows(out, stride, rows, values, h, d0, add)
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn mean_rows(&self, out: &mut [f32], stride: usize, rows: usize, values: &[f32], h: usize, d0: usize, add: bool) {
        let mut sum = vec![0f32; h];
        for i in 0..rows {
            let d = d0 + i;
            sum.fill(0.0);
            for &s in &self.src[self.start[d]..self.start[d + 1]] {
                for (t, f) in sum.iter_mut().zip(&values[s * h..(s + 1) * h]) {
                    *t += f;
                }
            }
            let w = self.inv[d];
            let row = &mut out[i * stride..i * stride + h];
            if add {
                for (v, s) in row.iter_mut().zip(&sum) {
                    *v += s * w;
                }
            } else {
                for (v, s) in row.iter_mut().zip(&sum) {
                    *v = s * w;
                }
            }
        }
    }

    /// The mean of `values` for every destination row.
    fn mean(&self, values: &[f32], h: usize) -> Vec<f32> {
        let n = self.inv.len();
        let mut out = vec![0f32; n * h];
        self.mean_into(&mut out, h, n, values, h, 0, false);
        out
    }

    /// `acc += mean(values)` for destination rows `d0..` (one row of `h` in `acc` each).
    fn add_mean(&self, acc: &mut [f32], values: &[f32], h: usize, d0: usize) {
        self.mean_into(acc, h, acc.len() / h.max(1), values, h, d0, true);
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
    /// The edge block's first-layer rows that read the edge's own columns (`he` and `x_e`), side
    /// by side: one product for both.
    edge_own: Vec<f32>,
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
                let edge = Perceptron::of(&r.edge)?;
                let (h, d_in) = (hidden, edge.l1.d_in);
                if d_in != 3 * h + EDGE_DIM {
                    return None;
                }
                let edge_own = [edge.l1.rows(0, h), edge.l1.rows(2 * h, EDGE_DIM)].concat();
                Some(RoundWeights {
                    edge,
                    edge_own,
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

    /// The same forward on another matrix kernel (the same bits: [`super::matmul`]), to check
    /// the code paths this CPU has against each other.
    pub fn with_kernel(mut self, kernel: Kernel) -> Inference {
        let mut all: Vec<&mut Perceptron> = vec![&mut self.phi_f, &mut self.phi_e, &mut self.phi_g];
        for r in &mut self.rounds {
            all.extend([&mut r.edge, &mut r.face, &mut r.global]);
        }
        all.extend([&mut self.head_f, &mut self.head_e]);
        for p in all {
            p.l1.kernel = kernel;
            p.l2.kernel = kernel;
        }
        self
    }

    /// The matrix kernel its products run on.
    pub fn kernel(&self) -> Kernel {
        self.phi_f.l1.kernel
    }

    /// The perceptron that reads the faces' mean (its first layer's columns `h..2h`) once the
    /// faces of stage `r` are known: stage 0 is the embedding, stage `r` the update of round
    /// `r - 1`. Round `r`'s edge update where there is an edge stream, the edge head after the
    /// last round. Its piece (the face rows times those columns) is computed with the faces.
    fn reader_of_faces(&self, r: usize) -> Option<&Perceptron> {
        if r < self.rounds.len() { self.edge_stream.then(|| &self.rounds[r].edge) } else { Some(&self.head_e) }
    }

    /// The multiply-adds of [`Inference::forward`] on `b`: its matrix products, the floor of its
    /// time at the machine's peak (`bench` prints both).
    pub fn macs(&self, b: &Batch) -> usize {
        let (h, nf, ne, ng) = (self.hidden, b.n_faces, b.n_edges, b.n_graphs);
        let full = |p: &Perceptron, m: usize| m * (p.l1.d_in * p.l1.d_out + p.l2.d_in * p.l2.d_out);
        let second = |p: &Perceptron, m: usize| m * p.l2.d_in * p.l2.d_out;
        let mut macs = full(&self.phi_f, nf) + full(&self.phi_e, ne) + full(&self.phi_g, ng);
        for r in &self.rounds {
            if self.edge_stream {
                macs += ne * (h + EDGE_DIM) * h + nf * h * h + ng * h * h + second(&r.edge, ne);
            }
            let own = if self.edge_stream { 3 * h } else { 2 * h };
            macs += nf * (own + FACE_DIM) * h + ng * h * h + second(&r.face, nf) + full(&r.global, ng);
        }
        macs + full(&self.head_f, nf) + (ne + nf) * h * h + second(&self.head_e, ne)
    }

    /// Face and edge role logits for every face and edge of `b` (the forward of
    /// [`Encoder::forward`]).
    pub fn forward(&self, b: &Batch) -> Logits {
        // Called from outside the thread pool (a save in the editor, `build`), each of the
        // forward's dozen parallel stages would be sent to the pool and waited for on its own, a
        // wake-up each: `bench`, b00153 on 2 threads, predict took 0.6–1.1 ms more than the same
        // forward run from inside the pool. So the whole forward goes to the pool once.
        if rayon::current_thread_index().is_none() && rayon::current_num_threads() > 1 {
            return rayon::scope(|_| self.forward_in_pool(b));
        }
        self.forward_in_pool(b)
    }

    /// [`Inference::forward`] on the calling thread, its parallel stages on the current pool.
    fn forward_in_pool(&self, b: &Batch) -> Logits {
        let h = self.hidden;
        let (nf, ne, ng) = (b.n_faces, b.n_edges, b.n_graphs);
        let (fd, ed) = (FACE_DIM, EDGE_DIM);
        let face_graph: Vec<usize> = b.face_graph.iter().map(|&g| g as usize).collect();
        let edge_graph: Vec<usize> = b.edge_graph.iter().map(|&g| g as usize).collect();
        let pool_f = Gather::pool(&b.face_graph, ng);
        let pool_e = Gather::pool(&b.edge_graph, ng);
        let faces_to_edges = Gather::new(&b.inc_f, &b.inc_e, ne);
        let edges_to_faces = Gather::new(&b.inc_e, &b.inc_f, nf);
        let faces_to_faces = Gather::new(&b.adj_b, &b.adj_a, nf);

        // The faces' and edges' embeddings side by side (neither reads the other), the faces with
        // the piece of them the first reader takes.
        let ((mut hf, mut from_faces), mut he) = rayon::join(
            || {
                let hf = self.phi_f.forward(&b.x_f, nf);
                let piece = self.reader_of_faces(0).map(|p| p.piece_alone(&hf, nf, h, h)).unwrap_or_default();
                (hf, piece)
            },
            || self.phi_e.forward(&b.x_e, ne),
        );
        let mut next_piece = vec![0f32; nf * h];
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
        let mut next_f = vec![0f32; nf * h];
        for (ri, r) in self.rounds.iter().enumerate() {
            if self.edge_stream {
                // he += edge(he ‖ mean of its faces ‖ x_e ‖ g): the faces' piece (multiplied on
                // the face rows with the faces) gathered, the per-building piece once per
                // building, both added to the bias; then one product for the edge's own columns
                // (he ‖ x_e).
                let p = &r.edge;
                let from_faces = &from_faces;
                let per_building = p.piece_alone(&g, ng, 2 * h + ed, h);
                let k = h + ed;
                row_blocks(&mut he, h, ne * (p.l1.d_in + h) * h, |e0, block| {
                    let rows = block.len() / h.max(1);
                    let mut x = Vec::with_capacity(rows * k);
                    for (i, own) in block.chunks_exact(h.max(1)).enumerate() {
                        x.extend_from_slice(own);
                        x.extend_from_slice(&b.x_e[(e0 + i) * ed..(e0 + i + 1) * ed]);
                    }
                    let mut acc = p.l1.bias_rows(rows);
                    faces_to_edges.add_mean(&mut acc, from_faces, h, e0);
                    add_per_building(&mut acc, &per_building, &edge_graph[e0..e0 + rows], h);
                    matmul_acc_with(p.l1.kernel, &mut acc, &x, &r.edge_own, (rows, k, h));
                    p.finish_add(block, &mut acc, rows);
                });
            }
            // hf += face(hf ‖ mean of its edges ‖ mean of its neighbours ‖ x_f ‖ g), into a
            // second buffer: every face reads its neighbours' rows of this round. The first four
            // pieces are laid side by side and multiplied at once (the layer's first rows). Each
            // block of new rows is multiplied by the next reader's face columns at once (the
            // same product on the same rows as alone: the same bits), so no stage of its own
            // waits for it.
            let p = &r.face;
            let per_building = p.piece_alone(&g, ng, 3 * h + fd, h);
            let (hf_now, he_now) = (&hf, &he);
            let k = 3 * h + fd;
            let reader = self.reader_of_faces(ri + 1);
            let (side, side_width) = match reader {
                Some(_) => (&mut next_piece[..], h),
                None => (&mut next_piece[..0], 0),
            };
            let macs = nf * (p.l1.d_in + h + side_width) * h;
            row_blocks_pair(&mut next_f, h, side, side_width, macs, |f0, block, piece| {
                let rows = block.len() / h.max(1);
                let own = &hf_now[f0 * h..(f0 + rows) * h];
                let mut x = vec![0f32; rows * k];
                for (i, row) in x.chunks_exact_mut(k).enumerate() {
                    row[..h].copy_from_slice(&own[i * h..(i + 1) * h]);
                    row[3 * h..].copy_from_slice(&b.x_f[(f0 + i) * fd..(f0 + i + 1) * fd]);
                }
                if self.edge_stream {
                    edges_to_faces.mean_into(&mut x[h..], k, rows, he_now, h, f0, false);
                }
                faces_to_faces.mean_into(&mut x[2 * h..], k, rows, hf_now, h, f0, false);
                let mut acc = p.l1.bias_rows(rows);
                add_per_building(&mut acc, &per_building, &face_graph[f0..f0 + rows], h);
                p.piece(&mut acc, &x, rows, 0, k);
                block.copy_from_slice(own);
                p.finish_add(block, &mut acc, rows);
                if let Some(q) = reader {
                    piece.fill(0.0);
                    q.piece(piece, block, rows, h, h);
                }
            });
            std::mem::swap(&mut hf, &mut next_f);
            if reader.is_some() {
                std::mem::swap(&mut from_faces, &mut next_piece);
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
        // The two heads side by side; the edge head's face piece came with the last faces.
        let (face, edge) = rayon::join(
            || self.head_f.forward(&hf, nf),
            || {
                let p = &self.head_e;
                let n_out = p.l2.d_out;
                let mut edge = vec![0f32; ne * n_out];
                row_blocks(&mut edge, n_out, ne * (p.l1.d_in + n_out) * h, |e0, block| {
                    let rows = block.len() / n_out.max(1);
                    let mut acc = p.l1.bias_rows(rows);
                    p.piece(&mut acc, &he[e0 * h..(e0 + rows) * h], rows, 0, h);
                    faces_to_edges.add_mean(&mut acc, &from_faces, h, e0);
                    block.copy_from_slice(&p.finish(acc, rows));
                });
                edge
            },
        );
        Logits { face, edge }
    }
}

/// Row-wise softmax of `rows × n` logits, as burn computes it (shifted by the row's maximum).
/// The exponential is the `libm` crate's, plain Rust: the platform's `expf` picks an FMA variant
/// at run time on some CPUs, whose last bit may differ.
pub fn softmax_rows(logits: &[f32], n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(logits.len());
    for row in logits.chunks_exact(n.max(1)) {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let start = out.len();
        out.extend(row.iter().map(|&x| libm::expf(x - max)));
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
        // A batch (its products cut into blocks) and two buildings of about 150 faces, of 2,694
        // and 463 edges (their round updates cut into blocks, with a ragged last one).
        for b in [batch_of(&(0..16).collect::<Vec<_>>()), batch_of(&[66]), batch_of(&[153])] {
            let on = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| inf.forward(&b));
            let one = on(1);
            for n in [2, 3] {
                let many = on(n);
                assert_eq!(many.face, one.face, "{n} threads, {} faces", b.n_faces);
                assert_eq!(many.edge, one.edge, "{n} threads, {} faces", b.n_faces);
            }
        }
    }

    #[test]
    fn the_same_bits_on_every_kernel_this_cpu_has() {
        // The portable kernel is what a CPU without AVX2 runs; AVX2 what one without AVX-512 runs.
        let (_, inf) = shipped();
        let b = batch_of(&[0, 66, 153]);
        let want = inf.clone().with_kernel(Kernel::Portable).forward(&b);
        for k in [Kernel::Avx2, Kernel::Avx512].into_iter().filter(|k| k.available()) {
            let got = inf.clone().with_kernel(k).forward(&b);
            assert!(got.face.iter().zip(&want.face).all(|(x, y)| x.to_bits() == y.to_bits()), "{k:?} faces");
            assert!(got.edge.iter().zip(&want.edge).all(|(x, y)| x.to_bits() == y.to_bits()), "{k:?} edges");
        }
        assert_eq!(inf.kernel(), Kernel::selected());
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

//! `proxybuild bench`: how long a prediction takes, the cost that every save in the editor pays.
//! Figures are medians over repeated runs, each beside the geometric rule baseline measured in
//! the same run on the same graph (these machines are noisy; ratios travel better than times).

use std::time::Instant;

use serde::Serialize;

use super::Model;
use crate::dataset::generator::generate;
use crate::graph::{self, Graph};
use crate::roles::RoleTable;
use crate::shell::Shell;

#[derive(Debug, Serialize)]
pub struct BenchReport {
    pub threads: usize,
    pub reps: usize,
    /// The single building: the generated building closest to the asked faces and edges.
    #[serde(flatten)]
    pub single: Building,
    /// The densest generated building of about the asked faces (the most edges within 15% of
    /// them): its round windows' segments make most of its edges.
    pub dense: Building,
    /// A batch of 16 generated buildings in one forward pass.
    pub batch_buildings: usize,
    pub batch_faces: usize,
    pub batch_ms: f64,
    pub buildings_per_s: f64,
    pub faces_per_s: f64,
    /// This machine's peak of fused multiply-adds (GFLOP/s, 2 a multiply-add; AVX-512 where the
    /// CPU has it) on one thread and on every thread at once.
    pub fma_peak_one: Option<f64>,
    pub fma_peak_all: Option<f64>,
}

/// The figures of one timed building.
#[derive(Debug, Serialize)]
pub struct Building {
    /// Its name in a seed-1 dataset, faces and edges.
    pub building: String,
    pub faces: usize,
    pub edges: usize,
    /// Median milliseconds: building the graph (features), predicting it, the rule baseline.
    pub graph_ms: f64,
    pub predict_ms: f64,
    /// The same encoder's logits through burn's forward (what prediction ran before
    /// `proxy::infer`), and predict_burn_ms / predict_ms.
    pub predict_burn_ms: f64,
    pub speedup_over_burn: f64,
    pub baseline_ms: f64,
    /// predict_ms / baseline_ms.
    pub predict_vs_baseline: f64,
    /// The forward in multiply-adds; `floor_ms` is what it would take at the FMA peak on every
    /// thread.
    pub forward_macs: usize,
    /// The plain forward alone (no graph to batch, no softmax or role table) on one thread and
    /// on every thread: [median, fastest] ms of `reps` runs. The fastest run shows what the code
    /// can do where a shared machine's neighbours leave it alone.
    pub forward_one_ms: Option<[f64; 2]>,
    pub forward_all_ms: Option<[f64; 2]>,
    pub floor_ms: Option<f64>,
    /// Predict's stages one at a time (median ms): the graph into a batch, the forward, the
    /// softmax into per-slot rows, the slope ranges (`admit`, with a copy of its input).
    pub stages_ms: Stages,
}

#[derive(Debug, Serialize)]
pub struct Stages {
    pub batch: f64,
    pub forward: f64,
    pub split: f64,
    pub admit: f64,
}

impl Building {
    fn human(&self, threads: usize, peaks: (Option<f64>, Option<f64>)) -> String {
        format!(
            "{} ({} faces, {} edges):\n  graph features {:.3} ms\n  predict        {:.3} ms   ({:.1}× the rule baseline, {:.3} ms; burn's forward {:.3} ms, {:.2}× slower)\n",
            self.building,
            self.faces,
            self.edges,
            self.graph_ms,
            self.predict_ms,
            self.predict_vs_baseline,
            self.baseline_ms,
            self.predict_burn_ms,
            self.speedup_over_burn,
        ) + &match (self.forward_one_ms, self.forward_all_ms) {
            (Some([m1, f1]), Some([ma, fa])) => format!(
                "  the forward alone: {m1:.3} ms median ({f1:.3} fastest) on 1 thread, {ma:.3} ms ({fa:.3}) on {threads}\n"
            ),
            _ => String::new(),
        } + &match (peaks, self.floor_ms) {
            ((Some(one), Some(all)), Some(floor)) => format!(
                "  its {:.1} M multiply-adds at this machine's FMA peak ({one:.0} GFLOP/s on one thread, {all:.0} on {threads} together) take {floor:.2} ms at least\n",
                self.forward_macs as f64 / 1e6,
            ),
            _ => format!("  the forward: {:.1} M multiply-adds\n", self.forward_macs as f64 / 1e6),
        } + &format!(
            "  predict's stages one at a time: batch {:.3} ms, forward {:.3}, softmax into rows {:.3}, slope ranges {:.3}\n",
            self.stages_ms.batch, self.stages_ms.forward, self.stages_ms.split, self.stages_ms.admit
        )
    }
}

impl BenchReport {
    pub fn human(&self) -> String {
        let peaks = (self.fma_peak_one, self.fma_peak_all);
        format!("medians of {} runs on {} thread(s)\nsingle building ", self.reps, self.threads)
            + &self.single.human(self.threads, peaks)
            + "the densest building of about as many faces, "
            + &self.dense.human(self.threads, peaks)
            + &format!(
                "batch of {} buildings ({} faces): {:.1} ms median → {:.0} buildings/s, {:.0} faces/s\n",
                self.batch_buildings, self.batch_faces, self.batch_ms, self.buildings_per_s, self.faces_per_s
            )
    }
}

/// Fused multiply-adds per second (GFLOP/s) on `threads` threads at once, each on its own
/// registers (no memory traffic), at the widest vectors the CPU has (AVX-512, else AVX2, the
/// kernels gemm picks the same way): the most any matrix product gets from this machine. `None`
/// without AVX2 and FMA.
pub fn fma_peak_gflops(threads: usize) -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        const ITERS: usize = 4_000_000;
        let wide = std::arch::is_x86_feature_detected!("avx512f");
        let lanes = if wide { 16 } else { 8 };
        let runs: Vec<f64> = (0..3)
            .map(|_| {
                let t = Instant::now();
                std::thread::scope(|s| {
                    for _ in 0..threads.max(1) {
                        s.spawn(|| {
                            // SAFETY: the CPU has the features each loop is compiled for
                            // (checked above).
                            std::hint::black_box(unsafe { if wide { fma_loop_512(ITERS) } else { fma_loop(ITERS) } })
                        });
                    }
                });
                (threads.max(1) * ITERS * 12 * lanes * 2) as f64 / t.elapsed().as_secs_f64() / 1e9
            })
            .collect();
        return Some(median(runs));
    }
    let _ = threads;
    None
}

/// `iters` rounds of 12 independent 8-wide fused multiply-adds (enough chains to hide the
/// latency of two FMA ports).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_loop(iters: usize) -> f32 {
    use std::arch::x86_64::*;
    let mut acc = [_mm256_set1_ps(0.0); 12];
    let (a, b) = (_mm256_set1_ps(1.000_000_1), _mm256_set1_ps(0.999_999_9));
    for _ in 0..iters {
        for v in &mut acc {
            *v = _mm256_fmadd_ps(*v, a, b);
        }
    }
    let mut lanes = [0f32; 8];
    let mut sum = 0.0;
    for v in acc {
        // SAFETY: `lanes` holds the 8 floats the store writes.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), v) };
        sum += lanes.iter().sum::<f32>();
    }
    sum
}

/// [`fma_loop`] 16 wide.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fma_loop_512(iters: usize) -> f32 {
    use std::arch::x86_64::*;
    let mut acc = [_mm512_set1_ps(0.0); 12];
    let (a, b) = (_mm512_set1_ps(1.000_000_1), _mm512_set1_ps(0.999_999_9));
    for _ in 0..iters {
        for v in &mut acc {
            *v = _mm512_fmadd_ps(*v, a, b);
        }
    }
    acc.iter().map(|&v| _mm512_reduce_add_ps(v)).sum()
}

/// A generated building (seed 1, index `i`) loaded as the loader would load its OBJ.
pub fn generated_shell(i: usize) -> Option<Shell> {
    generate(1, i).0.read_back()
}

/// The median of `v` (the upper one of an even count; 0 for none).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

fn time_ms(reps: usize, f: impl FnMut()) -> f64 {
    median(times_ms(reps, f))
}

/// `reps` timed runs of `f` after one to warm up (ms).
fn times_ms(reps: usize, mut f: impl FnMut()) -> Vec<f64> {
    f(); // warm-up
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect()
}

/// [median, fastest] of `reps` runs of the plain forward on `one`, on a pool of `threads`.
fn forward_ms(model: &Model, one: &super::batch::Batch, threads: usize, reps: usize) -> Option<[f64; 2]> {
    let inf = model.inference.as_ref()?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().ok()?;
    let t = pool.install(|| {
        times_ms(reps, || {
            std::hint::black_box(inf.forward(one));
        })
    });
    let fastest = t.iter().copied().fold(f64::INFINITY, f64::min);
    Some([median(t), fastest])
}

/// The figures of generated building `i` (its shell and graph); `peak_all` is the FMA peak of
/// every thread at once.
fn time_building(
    model: &Model,
    roles: &RoleTable,
    (i, shell, g): &(usize, Shell, Graph),
    reps: usize,
    peak_all: Option<f64>,
) -> Building {
    let graph_ms = time_ms(reps, || {
        std::hint::black_box(graph::build(shell));
    });
    let predict_ms = time_ms(reps, || {
        std::hint::black_box(model.predict(g));
    });
    let one = super::batch::Batch::new(&[g], None);
    let predict_burn_ms = time_ms(reps, || {
        std::hint::black_box(model.burn_logits(&one));
    });
    let baseline_ms = time_ms(reps, || {
        std::hint::black_box(super::baseline::predict(shell, g, roles));
    });
    let forward_macs = model.inference.as_ref().map_or(0, |inf| inf.macs(&one));
    let stages_ms = {
        let batch = time_ms(reps, || {
            std::hint::black_box(super::batch::Batch::new(&[g], None));
        });
        let (lf, le) = match &model.inference {
            Some(inf) => {
                let l = inf.forward(&one);
                (l.face, l.edge)
            }
            None => model.burn_logits(&one),
        };
        let forward = time_ms(reps, || {
            std::hint::black_box(model.inference.as_ref().map(|inf| inf.forward(&one)));
        });
        let split = time_ms(reps, || {
            std::hint::black_box(model.split(&[g], lf.clone(), le.clone()));
        });
        let raw = model.split(&[g], lf.clone(), le.clone()).pop();
        let admit = time_ms(reps, || {
            std::hint::black_box(raw.clone().map(|p| model.admit(p, g)));
        });
        Stages { batch, forward, split, admit }
    };
    let threads = rayon::current_num_threads();
    Building {
        building: format!("b{i:05}"),
        faces: g.faces.len(),
        edges: g.edges.len(),
        graph_ms,
        predict_ms,
        predict_burn_ms,
        speedup_over_burn: predict_burn_ms / predict_ms.max(1e-9),
        baseline_ms,
        predict_vs_baseline: predict_ms / baseline_ms.max(1e-9),
        forward_macs,
        forward_one_ms: forward_ms(model, &one, 1, reps),
        forward_all_ms: forward_ms(model, &one, threads, reps),
        floor_ms: peak_all.map(|p| 2.0 * forward_macs as f64 / p / 1e6),
        stages_ms,
    }
}

/// `target` is the single building's faces and edges.
pub fn run(model: &Model, roles: &RoleTable, target: [usize; 2], reps: usize) -> BenchReport {
    // The first 200 generated buildings: the one closest to the target size, the densest of
    // about its faces, and 16 for a batch.
    let shells: Vec<(usize, Shell, Graph)> = (0..200)
        .filter_map(|i| generated_shell(i).map(|s| (i, s)))
        .map(|(i, s)| {
            let g = graph::build(&s);
            (i, s, g)
        })
        .collect();
    let size = |s: &(usize, Shell, Graph)| [s.1.faces.len(), s.2.edges.len()];
    let off = |n: usize, t: usize| ((n.max(1) as f64) / (t.max(1) as f64)).ln().abs();
    let closest = shells
        .iter()
        .min_by(|a, b| {
            let d = |s| {
                let [f, e] = size(s);
                off(f, target[0]) + off(e, target[1])
            };
            d(a).total_cmp(&d(b))
        })
        .unwrap_or(&shells[0]);
    let about = |s: &&(usize, Shell, Graph)| size(s)[0].abs_diff(target[0]) * 100 <= target[0] * 15;
    let densest = shells.iter().filter(about).max_by_key(|s| (size(s)[1], std::cmp::Reverse(s.0))).unwrap_or(closest);
    let threads = rayon::current_num_threads();
    let (fma_peak_one, fma_peak_all) = (fma_peak_gflops(1), fma_peak_gflops(threads));
    let single = time_building(model, roles, closest, reps, fma_peak_all);
    let dense = time_building(model, roles, densest, reps, fma_peak_all);
    let refs: Vec<&Graph> = shells.iter().take(16).map(|(_, _, g)| g).collect();
    let batch_ms = time_ms(reps.div_ceil(5).max(3), || {
        std::hint::black_box(model.predict_many(&refs));
    });
    let batch_faces: usize = refs.iter().map(|g| g.faces.len()).sum();
    BenchReport {
        threads,
        reps,
        single,
        dense,
        batch_buildings: refs.len(),
        batch_faces,
        batch_ms,
        buildings_per_s: refs.len() as f64 / (batch_ms / 1e3).max(1e-9),
        faces_per_s: batch_faces as f64 / (batch_ms / 1e3).max(1e-9),
        fma_peak_one,
        fma_peak_all,
    }
}

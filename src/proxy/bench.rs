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
    /// The single building: its name in a seed-1 dataset, faces and edges.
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
    /// A batch of 16 generated buildings in one forward pass.
    pub batch_buildings: usize,
    pub batch_faces: usize,
    pub batch_ms: f64,
    pub buildings_per_s: f64,
    pub faces_per_s: f64,
}

impl BenchReport {
    pub fn human(&self) -> String {
        format!(
            "single building {} ({} faces, {} edges), median of {} runs on {} thread(s):\n  graph features {:.3} ms\n  predict        {:.3} ms   ({:.1}× the rule baseline, {:.3} ms; burn's forward {:.3} ms, {:.2}× slower)\nbatch of {} buildings ({} faces): {:.1} ms median → {:.0} buildings/s, {:.0} faces/s\n",
            self.building,
            self.faces,
            self.edges,
            self.reps,
            self.threads,
            self.graph_ms,
            self.predict_ms,
            self.predict_vs_baseline,
            self.baseline_ms,
            self.predict_burn_ms,
            self.speedup_over_burn,
            self.batch_buildings,
            self.batch_faces,
            self.batch_ms,
            self.buildings_per_s,
            self.faces_per_s
        )
    }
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

fn time_ms(reps: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm-up
    median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

pub fn run(model: &Model, roles: &RoleTable, target_faces: usize, reps: usize) -> BenchReport {
    // The first 200 generated buildings: the one closest to the target size, and 16 for a batch.
    let shells: Vec<(usize, Shell)> = (0..200).filter_map(|i| generated_shell(i).map(|s| (i, s))).collect();
    let (bi, single) = shells
        .iter()
        .min_by_key(|(_, s)| s.faces.len().abs_diff(target_faces))
        .map(|(i, s)| (*i, s.clone()))
        .unwrap_or_else(|| (0, shells[0].1.clone()));
    let g = graph::build(&single);
    let graph_ms = time_ms(reps, || {
        std::hint::black_box(graph::build(&single));
    });
    let predict_ms = time_ms(reps, || {
        std::hint::black_box(model.predict(&g));
    });
    let one = super::batch::Batch::new(&[&g], None);
    let predict_burn_ms = time_ms(reps, || {
        std::hint::black_box(model.burn_logits(&one));
    });
    let baseline_ms = time_ms(reps, || {
        std::hint::black_box(super::baseline::predict(&single, &g, roles));
    });
    let batch: Vec<Graph> = shells.iter().take(16).map(|(_, s)| graph::build(s)).collect();
    let refs: Vec<&Graph> = batch.iter().collect();
    let batch_ms = time_ms(reps.div_ceil(5).max(3), || {
        std::hint::black_box(model.predict_many(&refs));
    });
    let batch_faces: usize = batch.iter().map(|g| g.faces.len()).sum();
    BenchReport {
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        reps,
        building: format!("b{bi:05}"),
        faces: g.faces.len(),
        edges: g.edges.len(),
        graph_ms,
        predict_ms,
        predict_burn_ms,
        speedup_over_burn: predict_burn_ms / predict_ms.max(1e-9),
        baseline_ms,
        predict_vs_baseline: predict_ms / baseline_ms.max(1e-9),
        batch_buildings: batch.len(),
        batch_faces,
        batch_ms,
        buildings_per_s: batch.len() as f64 / (batch_ms / 1e3).max(1e-9),
        faces_per_s: batch_faces as f64 / (batch_ms / 1e3).max(1e-9),
    }
}

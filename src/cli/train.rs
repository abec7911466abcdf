//! `proxybuild train`: trains the face–edge bigraph encoder on a dataset written by `dataset`.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

use super::{Failure, print_out};

#[derive(Args)]
pub struct TrainArgs {
    /// Dataset folder (with train/ and val/).
    #[arg(long)]
    pub data: PathBuf,
    /// Where to write the model (.bpk, with a .json description beside it).
    #[arg(long, default_value = "model/encoder.bpk")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 30)]
    pub epochs: usize,
    /// Ablation: no edge stream (edges get no message passing, faces see no edges).
    #[arg(long)]
    pub no_edge_stream: bool,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 96)]
    pub hidden: usize,
    /// AdamW learning rate (lower it to fine-tune a resumed model).
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Stop after this many steps (quick runs).
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Use at most this many training buildings.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Continue from a checkpoint (OUT.ckpt.bpk is written after every epoch).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Print the training report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: TrainArgs) -> Result<(), Failure> {
    use proxybuild::proxy::{data, train};
    let roles = proxybuild::roles::RoleTable::shipped();
    let bad = |e: data::DataError| Failure { code: 2, error: e.into() };
    let t0 = std::time::Instant::now();
    let mut train_set = data::load_split(&a.data, "train", &roles).map_err(bad)?;
    if let Some(n) = a.limit {
        train_set.truncate(n);
    }
    let val_set = data::load_split(&a.data, "val", &roles).map_err(bad)?;
    tracing::info!(
        "read {} training and {} validation shells in {:.1} s",
        train_set.len(),
        val_set.len(),
        t0.elapsed().as_secs_f64()
    );
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", dir.display()) })?;
    }
    let cfg = train::TrainConfig {
        epochs: a.epochs,
        seed: a.seed,
        hidden: a.hidden,
        lr: a.lr,
        edge_stream: !a.no_edge_stream,
        max_steps: a.max_steps,
        ..Default::default()
    };
    let bar = indicatif::ProgressBar::new(0);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} steps  {msg}  [{elapsed_precise} < {eta_precise}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let (_, report) = train::train(
        &train_set,
        &val_set,
        &roles,
        cfg,
        train::Files { out: &a.out, resume: a.resume.as_deref() },
        |step, total, loss, val| {
            bar.set_length(total as u64);
            bar.set_position(step as u64);
            let v = val.map(|v| format!("  val face {:.3} edge {:.3}", v.face_acc, v.edge_acc)).unwrap_or_default();
            bar.set_message(format!("loss {loss:.4}{v}"));
            if !bar.is_hidden() {
                return;
            }
            if step % 50 == 0 || step == total {
                tracing::info!("step {step}/{total} loss {loss:.4}{v}");
            }
        },
    )
    .map_err(|e| Failure { code: 1, error: e.into() })?;
    bar.finish_and_clear();
    if a.json {
        return print_out(&(serde_json::to_string_pretty(&report).unwrap_or_default() + "\n"));
    }
    let mut text = format!(
        "{}: {} steps, median step {:.0} ms, best epoch {} (val score {:.4}), {:.0} s\n",
        a.out.display(),
        report.steps,
        report.median_step_ms,
        report.best_epoch,
        report.best_score,
        t0.elapsed().as_secs_f64()
    );
    for e in &report.history {
        text += &format!(
            "  epoch {:>3}  loss {:.4}  val face acc {:.4}  edge acc {:.4}  score {:.4}  {:.0} s\n",
            e.epoch, e.mean_loss, e.val_face_acc, e.val_edge_acc, e.val_score, e.seconds
        );
    }
    print_out(&text)
}

//! `proxybuild dataset`: labelled building shells (OBJ + NAME.labels.json per building) and card.json.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

use super::{Failure, print_out};

#[derive(Args)]
pub struct DatasetArgs {
    /// Number of buildings.
    #[arg(long, default_value_t = 1250)]
    pub count: usize,
    /// Seed of every random choice: same seed, same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (created; files in it are replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// Fractions per split.
    #[arg(long, default_value = "train=0.8,val=0.1,test=0.1", value_parser = proxybuild::dataset::Splits::parse)]
    pub split: proxybuild::dataset::Splits,
}

pub fn run(a: DatasetArgs) -> Result<(), Failure> {
    let start = std::time::Instant::now();
    let bar = indicatif::ProgressBar::new(a.count as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let card = proxybuild::dataset::write_dataset(&a.out, a.count, a.seed, a.split, |i| bar.set_position(i as u64))
        .map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", a.out.display()) })?;
    bar.finish_and_clear();
    let mut text = format!("{}: {} buildings in {:.1} s\n", a.out.display(), card.count, start.elapsed().as_secs_f64());
    for (name, s) in &card.per_split {
        text += &format!(
            "  {name:<5} {:>5} buildings  {:>8} face slots  {:>8} edge slots\n",
            s.buildings, s.face_slots, s.edge_slots
        );
    }
    print_out(&text)
}

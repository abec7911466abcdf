//! `proxybuild partition`: cuts the walls of a real shell into storeys and bays with window and door faces; writes OBJ.

use std::path::PathBuf;

use clap::Args;

use super::{Failure, ShellArgs, print_out};
use proxybuild::shell;

#[derive(Args)]
pub struct PartitionArgs {
    #[command(flatten)]
    pub shell: ShellArgs,
    /// Output OBJ (one `o` per shell, in the input's coordinates, Z up).
    #[arg(short, long)]
    pub out: PathBuf,
    /// Storey height in metres.
    #[arg(long, default_value_t = 3.0)]
    pub storey: f64,
    /// Target bay width in metres.
    #[arg(long, default_value_t = 3.0)]
    pub bay: f64,
    /// Print what was done as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: PartitionArgs) -> Result<(), Failure> {
    use proxybuild::dataset::partition::{PartitionOptions, partition_shell};
    if !(a.storey >= 2.0 && a.storey <= 10.0 && a.bay >= 1.0 && a.bay <= 20.0) {
        return Err(Failure {
            code: 2,
            error: anyhow::anyhow!("--storey must be in [2, 10] m and --bay in [1, 20] m"),
        });
    }
    let shells = shell::load(&a.shell.shell, &a.shell.options())?;
    let opts = PartitionOptions { storey: a.storey, bay: a.bay, ..Default::default() };
    let mut obj = format!("# proxybuild partition of {}: Z up, metres, input coordinates\n", a.shell.shell.display());
    let mut offset = 0;
    let mut reports = Vec::new();
    for (k, s) in shells.iter().enumerate() {
        let name = s.object.clone().unwrap_or_else(|| format!("shell{k}"));
        let (out, rep) = partition_shell(s, &proxybuild::graph::build(s), &name, opts, s.origin);
        out.obj_block(&mut obj, offset);
        offset += out.points.len();
        reports.push(serde_json::json!({"object": name, "report": rep}));
    }
    proxybuild::io::write_atomic(&a.out, obj.as_bytes())
        .map_err(|e| Failure { code: 1, error: anyhow::anyhow!("{}: {e}", a.out.display()) })?;
    if a.json {
        let text =
            serde_json::to_string_pretty(&serde_json::json!({"out": a.out.display().to_string(), "shells": reports}))
                .unwrap_or_default();
        return print_out(&(text + "\n"));
    }
    let (mut cut, mut windows, mut doors) = (0, 0, 0);
    for r in &reports {
        cut += r["report"]["walls_cut"].as_u64().unwrap_or(0);
        windows += r["report"]["windows"].as_u64().unwrap_or(0);
        doors += r["report"]["doors"].as_u64().unwrap_or(0);
    }
    print_out(&format!(
        "{}: {} shell(s), {cut} walls cut, {windows} windows, {doors} doors\n",
        a.out.display(),
        reports.len()
    ))
}

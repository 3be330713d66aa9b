//! `trainer merge`: the shards of an evaluation joined into the table one machine prints.

use anyhow::{Context, Result};
use std::path::PathBuf;

/// `trainer merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard folders.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Write the merged episodes and summary here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Merges, writes the merged folder if asked, prints the summary.
pub fn run(args: MergeArgs) -> Result<()> {
    if let Some(out) = &args.out {
        // The same folder however it is spelled (`a`, `./a`, a symlink to it).
        let same = |d: &PathBuf| match (d.canonicalize(), out.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => d == out,
        };
        if let Some(input) = args.dirs.iter().find(|d| same(d)) {
            anyhow::bail!(
                "--out {} is the shard folder {} given to merge: the merge would overwrite \
                 that shard's records; choose another --out",
                out.display(),
                input.display()
            );
        }
    }
    let refs: Vec<&std::path::Path> = args.dirs.iter().map(|d| d.as_path()).collect();
    let report = evaluation::eval::merge(&refs)?;
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let _lock = ars::lock::RunLock::acquire(out)?;
        evaluation::eval::write(&report, out)?;
    }
    super::eval::print_summary(&report, args.json);
    Ok(())
}

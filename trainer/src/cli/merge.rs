//! `trainer merge`: the shards of an evaluation joined into the table one machine prints.

use anyhow::Result;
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
    let refs: Vec<&std::path::Path> = args.dirs.iter().map(|d| d.as_path()).collect();
    let report = evaluation::eval::merge(&refs)?;
    if let Some(out) = &args.out {
        evaluation::eval::write(&report, out)?;
    }
    super::eval::print_summary(&report, args.json);
    Ok(())
}

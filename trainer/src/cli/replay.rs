//! `trainer replay`: re-run a recorded trace and compare it bit for bit.

use anyhow::{bail, Context, Result};
use shared_types::cli::CommonArgs;
use std::path::PathBuf;

/// `trainer replay`.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The trace file (written by `eval --trace`, or a realtime one by `sim-server serve --mode
    /// realtime --trace DIR`: re-run from the targets the servos got, with no clock).
    pub file: PathBuf,
    /// Exit non-zero unless the replay is bit-identical.
    #[arg(long)]
    pub verify: bool,
    /// Also export the recorded trace as CSV to this file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Also write a Rerun recording of the recorded trace to this .rrd file (needs a trainer
    /// built with `--features rerun`; view with `rerun FILE.rrd`). A realtime trace's
    /// recording shows its deadline misses on a `servo targets` lane.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
}

/// Replays the trace (and exports it as CSV if asked).
pub fn run(args: ReplayArgs, common: &CommonArgs) -> Result<()> {
    let ReplayArgs {
        file,
        verify,
        csv,
        rerun,
    } = args;
    if let Some(out) = &rerun {
        evaluation::recording::ensure_available(out)?;
    }
    // The trace stores the robot and config it ran with; other ones would be ignored.
    if let Some(flag) = [("--urdf", &common.urdf), ("--config", &common.config)]
        .iter()
        .find_map(|(f, v)| v.as_ref().map(|_| *f))
    {
        bail!(
            "replay: {flag} is not used: a trace is re-run with the robot and config \
             stored in it (see `trainer replay --help`); drop {flag}"
        );
    }
    let name = file.display().to_string();
    if rollouts::rt_replay::is_realtime(&file) {
        if csv.is_some() {
            bail!("replay: --csv is not available for realtime traces ({name}); drop --csv");
        }
        let t = rollouts::rt_replay::load(&file)?;
        let r = rollouts::rt_replay::replay(&t, &name)?;
        println!("{name}: {}", rollouts::rt_replay::describe(&r, &t));
        if let Some(out) = rerun {
            let n = evaluation::recording::write_realtime(
                &t,
                &name,
                &format!("realtime trace `{name}`"),
                &out,
            )
            .with_context(|| format!("writing the recording {}", out.display()))?;
            println!("wrote {n} steps to {}", out.display());
        }
        if verify && !r.identical() {
            bail!("{name}: replay is not bit-identical");
        }
        return Ok(());
    }
    let t = rollouts::trace::load(&file)?;
    if let Some(out) = csv {
        rollouts::container::write_atomic(&out, rollouts::trace::to_csv(&t).as_bytes())?;
        println!("wrote {} steps to {}", t.steps.len(), out.display());
    }
    let r = rollouts::trace::replay(&t, &name)?;
    println!("{name}: {}", rollouts::trace::describe(&r));
    if let Some(out) = rerun {
        // From the trace's own steps, whatever the re-run gave.
        let n = evaluation::recording::write(&t, &name, &format!("trace `{name}`"), &out)
            .with_context(|| format!("writing the recording {}", out.display()))?;
        println!("wrote {n} steps to {}", out.display());
    }
    if verify && !r.identical() {
        bail!("{name}: replay is not bit-identical");
    }
    Ok(())
}

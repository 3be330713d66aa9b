//! `trainer reproduce` at a tiny scale: the report has every section the README lists, a second
//! run resumes (it runs no rollout at all and writes the same report), and a larger
//! `--iterations` extends the three trainings from their checkpoints instead of restarting them.

use evaluation::reproduce::{self, ReproduceInputs, Scale};
use rollouts::pool::{
    ControllerSetup, InProcessPool, PoolError, RolloutBackend, RolloutOutcome, RolloutTask,
};
use shared_types::config::SimConfig;
use shared_types::robot::RobotDescription;
use std::cell::Cell;
use std::path::Path;
use std::rc::Rc;

/// Counts the batches the backends it wraps run.
struct Counting {
    inner: InProcessPool,
    batches: Rc<Cell<usize>>,
}

impl RolloutBackend for Counting {
    fn run_batch_observed(
        &mut self,
        tasks: &[RolloutTask],
        finished: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RolloutOutcome>, PoolError> {
        self.batches.set(self.batches.get() + 1);
        self.inner.run_batch_observed(tasks, finished)
    }

    fn workers(&self) -> usize {
        self.inner.workers()
    }
}

fn tiny(iterations: u64) -> Scale {
    Scale {
        name: "test",
        iterations,
        directions: 2,
        episode_steps: 100,
        survival_episodes: 2,
        survival_max_steps: 100,
        slope_episodes: 2,
        slope_max_steps: 200,
        sweep_episodes: 6,
        sweep_max_steps: 100,
    }
}

/// Runs a reproduction into `out`; its report and how many batches it ran.
fn reproduce(out: &Path, scale: Scale) -> (String, usize) {
    let batches = Rc::new(Cell::new(0));
    let counter = batches.clone();
    let mut factory = move |setup: &ControllerSetup| -> Result<Box<dyn RolloutBackend>, PoolError> {
        Ok(Box::new(Counting {
            inner: InProcessPool::new(setup, 2)?,
            batches: counter.clone(),
        }))
    };
    let mut log = |_: &str| {};
    let path = reproduce::run(ReproduceInputs {
        scale,
        out,
        seed: 2,
        robot: RobotDescription::bundled(),
        robot_urdf: shared_types::robot::BUNDLED_URDF.to_owned(),
        sim: SimConfig::default(),
        backend: &mut factory,
        log: &mut log,
    })
    .expect("reproduce");
    assert_eq!(path, out.join("report.md"));
    (std::fs::read_to_string(path).unwrap(), batches.get())
}

/// The report up to its `## Run` section (wall times live there).
fn results(report: &str) -> &str {
    report.split("## Run").next().unwrap()
}

fn curve(out: &Path, space: &str) -> Vec<String> {
    let p = out.join("train").join(space).join("curve.csv");
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// A curve row's evaluation columns: iteration, eval return, eval distance, falls.
fn evaluation(row: &str) -> Vec<&str> {
    row.split(',').take(4).collect()
}

#[test]
fn reproduce_reports_resumes_and_extends() {
    let dir = std::env::temp_dir().join(format!("quadsim-reproduce-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let spaces = ["imu", "imu-force", "imu-contacts"];

    let (first, batches) = reproduce(&dir, tiny(1));
    assert!(batches > 0);
    for section in [
        "## GRF sensors (paper §III, Tables I–II)",
        "## Training (paper §IV, Fig. 4)",
        "## Survival, 0.104 m terrain (Table III, Fig. 5)",
        "## Adaptability, 0.128 m terrain (Fig. 6)",
        "## Slope course (Table IV)",
        "## Flat-ground stability (Fig. 7)",
        "## Push recovery",
        "## Terrain-height sweep (beyond the paper)",
        "## The paper's claims beside ours",
        "## Run",
    ] {
        assert!(first.contains(section), "no {section:?} in the report");
    }
    for space in spaces {
        assert!(
            first.contains(&format!("| {space} ")),
            "no training row for {space}"
        );
        assert_eq!(curve(&dir, space).len(), 1 + 2, "header, rows 0 and 1");
    }
    for fig in ["fig4-training.png", "fig4-training-distance.png"] {
        assert!(dir.join(fig).exists(), "{fig}");
    }
    let before: Vec<Vec<String>> = spaces.iter().map(|s| curve(&dir, s)).collect();

    // The same command again: every training is finished and every evaluation folder matches
    // its plan, so nothing runs and the results are the same text.
    let (again, batches) = reproduce(&dir, tiny(1));
    assert_eq!(batches, 0, "a finished reproduction runs no rollout");
    assert_eq!(results(&again), results(&first));

    // A larger --iterations: each training continues from its checkpoint: row 0 is kept to the
    // bit, its wall time included (a restart would have run it again), and the old final
    // evaluation is run again with the new update's exploration (θ_1: the same numbers).
    let (extended, _) = reproduce(&dir, tiny(2));
    assert!(
        extended.contains("2 iterations × 2 directions"),
        "{}",
        results(&extended)
    );
    for (space, old) in spaces.iter().zip(&before) {
        let new = curve(&dir, space);
        assert_eq!(new.len(), 1 + 3, "{space}: rows 0, 1, 2");
        assert_eq!(new[1], old[1], "{space}: row 0 is kept as it was");
        // Now with update 2's exploration beside it (the columns after the 4th).
        assert_eq!(
            evaluation(&new[2]),
            evaluation(&old[2]),
            "{space}: θ_1 again"
        );
        assert_ne!(new[2], old[2]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

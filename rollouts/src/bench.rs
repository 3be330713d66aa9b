//! `trainer bench`: one paper-sized ARS iteration's batch (16 directions × 2 rollouts × 5000
//! steps, plus the evaluation rollout), timed with 1 and 2 workers, through the IPC pool
//! (`sim-server serve` processes) and the in-process pool (threads), interleaved.
//!
//! Each repeat runs the four configurations back to back (IPC 1, in-process 1, IPC 2,
//! in-process 2), so that a change in the machine's load between repeats hits all four alike;
//! the ratios (IPC over in-process at equal workers, 1 over 2 workers) are taken within a
//! repeat and reported as median and spread. Starting the workers is not timed.

use crate::backend::PoolVia;
use crate::pool::{PoolError, RolloutBackend, RolloutTask};
use serde::Serialize;
use sim_server::bench::Spread;

/// The configurations of one repeat, in run order.
pub const CONFIGURATIONS: [(PoolVia, usize); 4] = [
    (PoolVia::Ipc, 1),
    (PoolVia::Inproc, 1),
    (PoolVia::Ipc, 2),
    (PoolVia::Inproc, 2),
];

/// Wall times of one configuration.
#[derive(Clone, Debug, Serialize)]
pub struct Timed {
    /// Where the rollouts ran.
    pub backend: PoolVia,
    /// Workers.
    pub workers: usize,
    /// Seconds for the whole batch, per repeat.
    pub iteration_s: Spread,
    /// Control steps simulated in one batch.
    pub simulated_steps: u64,
    /// Simulated control steps per second of wall time (median).
    pub steps_per_s: f64,
    /// The share of the workers' time spent idle at the batch's end, per repeat: from each
    /// worker's last episode to the batch's last (a batch waits for its slowest episode, and
    /// episodes end early on falls). 0 with one worker.
    pub tail_idle_share: Spread,
}

/// What `trainer bench` measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// CPUs this process may use, as the IPC pool counts them (its affinity mask and its
    /// cgroup's CPU quota): what the figures were measured on.
    pub cores: usize,
    /// Rollouts per batch.
    pub rollouts: usize,
    /// Every configuration.
    pub timed: Vec<Timed>,
    /// Wall time of 1 worker over 2, per backend (within each repeat).
    pub scaling_ipc: Spread,
    /// As `scaling_ipc`, in process.
    pub scaling_inproc: Spread,
    /// IPC wall time over in-process wall time, 1 worker (> 1: IPC is slower).
    pub ipc_over_inproc_1_worker: Spread,
    /// The same with 2 workers.
    pub ipc_over_inproc_2_workers: Spread,
}

impl BenchReport {
    /// One configuration's timing.
    pub fn get(&self, backend: PoolVia, workers: usize) -> Option<&Timed> {
        self.timed
            .iter()
            .find(|t| t.backend == backend && t.workers == workers)
    }
}

/// Runs `tasks` `repeats` times in each of [`CONFIGURATIONS`]; `make` starts a backend.
pub fn run(
    tasks: &[RolloutTask],
    repeats: usize,
    backends: &[PoolVia],
    make: &mut dyn FnMut(PoolVia, usize) -> Result<Box<dyn RolloutBackend>, PoolError>,
) -> Result<BenchReport, PoolError> {
    let configs: Vec<(PoolVia, usize)> = CONFIGURATIONS
        .into_iter()
        .filter(|(b, _)| backends.contains(b))
        .collect();
    // wall[c][r], idle[c][r]: configuration c, repeat r.
    let mut wall = vec![Vec::new(); configs.len()];
    let mut idle = vec![Vec::new(); configs.len()];
    let mut steps = vec![0u64; configs.len()];
    for _ in 0..repeats.max(1) {
        for (c, &(backend, workers)) in configs.iter().enumerate() {
            let mut b = make(backend, workers)?;
            let ends = std::sync::Mutex::new(Vec::with_capacity(tasks.len()));
            let started = std::time::Instant::now();
            let outcomes = b.run_batch_observed(tasks, &|_| {
                if let Ok(mut e) = ends.lock() {
                    e.push(started.elapsed().as_secs_f64());
                }
            })?;
            wall[c].push(started.elapsed().as_secs_f64());
            idle[c].push(tail_idle_share(
                ends.into_inner().unwrap_or_default(),
                workers,
            ));
            steps[c] = outcomes.iter().map(|o| o.result.steps).sum();
        }
    }
    let index = |b: PoolVia, w: usize| configs.iter().position(|&x| x == (b, w));
    let ratio = |num: Option<usize>, den: Option<usize>| match (num, den) {
        (Some(n), Some(d)) => {
            Spread::of(wall[n].iter().zip(&wall[d]).map(|(a, b)| a / b).collect())
        }
        _ => Spread::of(Vec::new()),
    };
    let (ipc1, ipc2) = (index(PoolVia::Ipc, 1), index(PoolVia::Ipc, 2));
    let (in1, in2) = (index(PoolVia::Inproc, 1), index(PoolVia::Inproc, 2));
    let report = BenchReport {
        cores: crate::ipc_pool::cores(),
        rollouts: tasks.len(),
        scaling_ipc: ratio(ipc1, ipc2),
        scaling_inproc: ratio(in1, in2),
        ipc_over_inproc_1_worker: ratio(ipc1, in1),
        ipc_over_inproc_2_workers: ratio(ipc2, in2),
        timed: configs
            .iter()
            .zip(wall)
            .zip(idle)
            .zip(&steps)
            .map(|(((&(backend, workers), w), i), &s)| {
                let iteration_s = Spread::of(w);
                Timed {
                    backend,
                    workers,
                    steps_per_s: s as f64 / iteration_s.median,
                    simulated_steps: s,
                    iteration_s,
                    tail_idle_share: Spread::of(i),
                }
            })
            .collect(),
    };
    Ok(report)
}

/// The idle share of `workers`' time at a batch's end, from the times (s since the batch began)
/// at which its episodes ended: each worker idles from the end of its last episode to the end
/// of the batch's last, and a worker that got no episode idles throughout. Workers take
/// episodes from one queue, so a worker that finds it empty has ended its last episode, and
/// every episode ending after that is another worker's last: the last `workers` ends are the
/// workers' last episodes. 0 with one worker.
pub fn tail_idle_share(mut ends: Vec<f64>, workers: usize) -> f64 {
    ends.sort_by(f64::total_cmp);
    let Some(&batch_end) = ends.last() else {
        return 0.0;
    };
    if workers == 0 || batch_end <= 0.0 {
        return 0.0;
    }
    let last = &ends[ends.len().saturating_sub(workers)..];
    let never_ran = workers - last.len();
    let idle = last.iter().map(|e| batch_end - e).sum::<f64>() + never_ran as f64 * batch_end;
    idle / (workers as f64 * batch_end)
}

impl BenchReport {
    /// The report as text.
    pub fn text(&self, directions: usize, episode_steps: u64) -> String {
        let steps = self.timed.first().map_or(0, |t| t.simulated_steps);
        let mut out = format!(
            "one ARS iteration: {} rollouts ({directions} directions x 2 + evaluation) of up to {episode_steps} steps, {steps} simulated steps, {} CPUs\n",
            self.rollouts, self.cores
        );
        for t in &self.timed {
            let s = &t.iteration_s;
            let name = match t.backend {
                PoolVia::Ipc => "ipc",
                PoolVia::Inproc => "in-process",
            };
            out += &format!(
                "  {name:<10} {} worker{}: {:>7.2} s  {:>8.0} steps/s  (median of {}; {:.2}–{:.2} s); idle at the end {:.1} %\n",
                t.workers,
                if t.workers == 1 { " " } else { "s" },
                s.median,
                t.steps_per_s,
                s.values.len(),
                s.min,
                s.max,
                100.0 * t.tail_idle_share.median
            );
        }
        let line = |name: &str, s: &Spread| {
            if s.values.is_empty() {
                String::new()
            } else {
                format!(
                    "  {name}: {:.3} (median; {:.3}–{:.3})\n",
                    s.median, s.min, s.max
                )
            }
        };
        out += &line("scaling 1 -> 2 workers, ipc", &self.scaling_ipc);
        out += &line("scaling 1 -> 2 workers, in-process", &self.scaling_inproc);
        out += &line(
            "ipc / in-process wall time, 1 worker",
            &self.ipc_over_inproc_1_worker,
        );
        out += &line(
            "ipc / in-process wall time, 2 workers",
            &self.ipc_over_inproc_2_workers,
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::tail_idle_share;

    /// Two workers, a 10 s batch: one worker's last episode ends at 8 s, the other's at 10 s,
    /// so 2 of their 20 worker-seconds are idle; earlier ends do not count. A worker that got
    /// no episode idles throughout; one worker never waits.
    #[test]
    fn the_tail_is_each_workers_last_episode_to_the_batchs_last() {
        let share = tail_idle_share(vec![3.0, 10.0, 5.0, 8.0], 2);
        assert!((share - 0.1).abs() < 1e-12, "{share}");
        assert_eq!(tail_idle_share(vec![4.0], 2), 0.5);
        assert_eq!(tail_idle_share(vec![4.0, 9.5], 1), 0.0);
        assert_eq!(tail_idle_share(Vec::new(), 2), 0.0);
    }
}

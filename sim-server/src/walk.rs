//! The walking GRF check: the foot-joint GRF sensor against the contact-impulse
//! truth while the robot walks, not only while it stands (Tables I–II).
//!
//! The open-loop Bezier gait (θ = 0, the controller core that `trainer rollout --policy zero`
//! runs, driven here without a policy) walks on flat ground. Every control step, for every foot, the difference between the sensor
//! reading `F_l` (eq. 1–2: foot-joint reaction rotated by the FK of the measured angles) and
//! the narrow phase's contact force on that foot, both in the base frame (N), is a 3-vector
//! `d`; the figure is `sqrt(mean over steps and feet of |d|²)` as a percentage of the robot's
//! weight. The two differ by the foot's own weight and inertia (5 g: 0.05 N standing, more in
//! swing) and by how far the solver's joint impulse has converged within the substep.

use crate::sim::{Sim, StepError, GRAVITY_M_S2};
use quadsim_controller::{ActionScaling, Controller, ControllerError, GaitConfig, NominalStance};
use serde::Serialize;
use shared_types::config::SimConfig;
use shared_types::observation::ObservationSpace;
use shared_types::scenario::Scenario;
use shared_types::NUM_LEGS;

/// Why the walk stopped.
#[derive(Debug, thiserror::Error)]
pub enum WalkError {
    /// The controller core could not be built or refused a reading.
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    /// The sim refused the targets.
    #[error("sim: {0}")]
    Sim(#[from] StepError),
}

/// The walking GRF figures of one open-loop walk.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WalkReport {
    /// Control steps walked.
    pub steps: u64,
    /// Robot weight m·g (N).
    pub weight_n: f64,
    /// RMS over steps and feet of |F_joint − F_contact|, base frame (% of the weight).
    pub grf_rms_pct_of_weight: f64,
    /// The same RMS per foot, `[FL, FR, BL, BR]` (% of the weight).
    pub grf_rms_pct_by_foot: [f64; NUM_LEGS],
    /// The largest single |F_joint − F_contact| of any foot and step (% of the weight).
    pub grf_max_pct_of_weight: f64,
    /// Forward progress of the base along world x (m).
    pub distance_m: f64,
    /// Sideways drift along world y (m).
    pub lateral_m: f64,
    /// Whether the robot fell (the walk stops there).
    pub fallen: bool,
}

/// Walks the open-loop gait on flat ground (seed 0) for `steps` control steps and compares the
/// GRF sensor with the contact truth at every step.
///
/// The gait is the controller core's open loop (θ = 0, identity normalization, default gait
/// and action scaling), its stance the default standing pose: the targets every quadsim
/// process computes for the zero policy.
pub fn walk(sim: &mut Sim, steps: u64) -> Result<WalkReport, WalkError> {
    let mut controller = Controller::<f64>::new(
        sim.kinematics(),
        ObservationSpace::ImuContacts,
        &GaitConfig::default(),
        &ActionScaling::default(),
        sim.config().control_dt_s,
        NominalStance::JointAngles(SimConfig::default().stand_q_joint),
    )?;
    let mut sample = *sim.reset(&Scenario::flat(), 0);
    let start = sample.truth.base_pos_f_world;
    let weight_n = sim.robot_mass_kg() * GRAVITY_M_S2;
    let mut sum_sq = [0.0; NUM_LEGS];
    let mut max_n: f64 = 0.0;
    let mut n = 0u64;
    while n < steps && !sample.has_fallen() {
        let targets = controller.step(&sample.sensors())?;
        sample = *sim.step(&targets)?;
        n += 1;
        for (leg, acc) in sum_sq.iter_mut().enumerate() {
            let (f, c) = (
                sample.grf_f_base[leg],
                sample.truth.grf_contacts_f_base[leg],
            );
            let d2 = (0..3).map(|a| (f[a] - c[a]).powi(2)).sum::<f64>();
            *acc += d2;
            max_n = max_n.max(d2.sqrt());
        }
    }
    let pct = |rms_n: f64| 100.0 * rms_n / weight_n;
    let steps_f = (n as f64).max(1.0);
    let by_foot = sum_sq.map(|s| pct((s / steps_f).sqrt()));
    let all = (sum_sq.iter().sum::<f64>() / (steps_f * NUM_LEGS as f64)).sqrt();
    let p = sample.truth.base_pos_f_world;
    Ok(WalkReport {
        steps: n,
        weight_n,
        grf_rms_pct_of_weight: pct(all),
        grf_rms_pct_by_foot: by_foot,
        grf_max_pct_of_weight: pct(max_n),
        distance_m: p[0] - start[0],
        lateral_m: p[1] - start[1],
        fallen: sample.has_fallen(),
    })
}

impl WalkReport {
    /// The report as text.
    pub fn text(&self) -> String {
        let f = self.grf_rms_pct_by_foot;
        format!(
            "Walking GRF check: open-loop gait on flat ground, {} steps\n\
             |F_joint - F_contact| (base frame), RMS over steps and feet: {:.2} % of the weight ({:.3} N of {:.3} N)\n\
             per foot FL {:.2} %  FR {:.2} %  BL {:.2} %  BR {:.2} %; largest single step {:.2} %\n\
             walked {:.3} m forward, {:.3} m sideways, fallen {}\n",
            self.steps,
            self.grf_rms_pct_of_weight,
            self.grf_rms_pct_of_weight * self.weight_n / 100.0,
            self.weight_n,
            f[0],
            f[1],
            f[2],
            f[3],
            self.grf_max_pct_of_weight,
            self.distance_m,
            self.lateral_m,
            self.fallen
        )
    }
}

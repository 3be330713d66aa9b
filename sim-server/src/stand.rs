//! The GRF verification of paper §III (Tables I–II): the robot stands still on flat ground or a
//! tilted plane; the four base-frame foot forces must add up to the weight, and on an incline of
//! angle α the resultant must lean by α in the base frame (θ = atan(Fx / Fz)).

use crate::sim::{Sim, GRAVITY_M_S2};
use serde::Serialize;
use shared_types::scenario::{Scenario, Terrain};
use shared_types::{LEGS, NUM_LEGS};

/// The Table I/II figures of one stand.
#[derive(Clone, Debug, Serialize)]
pub struct StandReport {
    /// Robot weight m·g (N).
    pub weight_n: f64,
    /// Per-foot base-frame GRF by the configured method (N), `[FL, FR, BL, BR]`.
    pub feet_n: [[f64; 3]; NUM_LEGS],
    /// Their sum (N).
    pub total_n: [f64; 3],
    /// |total| (N).
    pub resultant_n: f64,
    /// θ = atan(Fx / Fz) (degrees, the table's unit).
    pub angle_deg: f64,
    /// The contact-impulse ground truth summed over the feet, base frame (N).
    pub contact_total_n: [f64; 3],
    /// Base height above the ground at the end (m).
    pub base_height_m: f64,
    /// Base origin's movement over the last second (m): it should stand still.
    pub creep_last_s_m: f64,
}

/// Drops the robot on flat ground (or a plane rising along +x by `incline_rad`), holds the
/// standing pose for `seconds`, and averages the forces over the last 0.5 s.
pub fn stand(sim: &mut Sim, incline_rad: f64, seconds: f64) -> StandReport {
    let terrain = if incline_rad == 0.0 {
        Terrain::Flat
    } else {
        Terrain::Incline {
            slope_rad: incline_rad,
        }
    };
    sim.reset(&Scenario::on(terrain), 0);
    let targets = sim.stand_targets();
    let dt = sim.config().control_dt_s;
    let steps = (seconds / dt).round().max(1.0) as u64;
    let avg_from = steps.saturating_sub((0.5 / dt).round() as u64);
    let creep_from = steps.saturating_sub((1.0 / dt).round() as u64);
    let mut feet = [[0.0; 3]; NUM_LEGS];
    let mut truth = [0.0; 3];
    let mut n = 0.0;
    let mut pos_at_creep_start = sim.sample().truth.base_pos_f_world;
    for k in 0..steps {
        // The stand targets are finite by construction; a refused step cannot happen here.
        let s = match sim.step(&targets) {
            Ok(s) => s,
            Err(_) => break,
        };
        if k == creep_from {
            pos_at_creep_start = s.truth.base_pos_f_world;
        }
        if k >= avg_from {
            n += 1.0;
            for (foot, (grf, contact)) in feet
                .iter_mut()
                .zip(s.grf_f_base.iter().zip(&s.truth.grf_contacts_f_base))
            {
                for a in 0..3 {
                    foot[a] += grf[a];
                    truth[a] += contact[a];
                }
            }
        }
    }
    let n = f64::max(n, 1.0);
    for f in feet.iter_mut() {
        for a in f.iter_mut() {
            *a /= n;
        }
    }
    for a in truth.iter_mut() {
        *a /= n;
    }
    let mut total = [0.0; 3];
    for f in &feet {
        for a in 0..3 {
            total[a] += f[a];
        }
    }
    let s = sim.sample();
    let p = s.truth.base_pos_f_world;
    let creep = ((p[0] - pos_at_creep_start[0]).powi(2)
        + (p[1] - pos_at_creep_start[1]).powi(2)
        + (p[2] - pos_at_creep_start[2]).powi(2))
    .sqrt();
    StandReport {
        weight_n: sim.robot_mass_kg() * GRAVITY_M_S2,
        feet_n: feet,
        total_n: total,
        resultant_n: (total[0].powi(2) + total[1].powi(2) + total[2].powi(2)).sqrt(),
        angle_deg: total[0].atan2(total[2]).to_degrees(),
        contact_total_n: truth,
        base_height_m: s.truth.base_height_m,
        creep_last_s_m: creep,
    }
}

impl StandReport {
    /// The report as the paper's table.
    pub fn table(&self, title: &str) -> String {
        let mut out = format!(
            "{title}\n{:<6} {:>9} {:>9} {:>9}   (N, base frame)\n",
            "Foot", "fx", "fy", "fz"
        );
        for leg in LEGS {
            let f = self.feet_n[leg.index()];
            out += &format!(
                "{:<6} {:>9.3} {:>9.3} {:>9.3}\n",
                leg.name(),
                f[0],
                f[1],
                f[2]
            );
        }
        let t = self.total_n;
        out += &format!(
            "{:<6} Fx = {:.3}  Fy = {:.3}  Fz = {:.3}\n",
            "Total", t[0], t[1], t[2]
        );
        out += &format!(
            "Resultant F = {:.3} N; theta = atan(Fx/Fz) = {:.3} deg; weight = {:.3} N\n",
            self.resultant_n, self.angle_deg, self.weight_n
        );
        let c = self.contact_total_n;
        out += &format!(
            "Contact-impulse truth: Fx = {:.3}  Fy = {:.3}  Fz = {:.3}; base height {:.4} m, creep {:.2} mm/s\n",
            c[0],
            c[1],
            c[2],
            self.base_height_m,
            self.creep_last_s_m * 1000.0
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::config::SimConfig;
    use shared_types::robot::RobotDescription;

    #[test]
    fn the_report_is_consistent_with_its_feet() {
        let mut sim = Sim::new(RobotDescription::bundled(), SimConfig::default()).unwrap();
        let r = stand(&mut sim, 0.0, 1.0);
        assert_eq!(sim.sample().step, 100, "1 s at 100 Hz");
        for a in 0..3 {
            let sum: f64 = r.feet_n.iter().map(|f| f[a]).sum();
            assert_eq!(r.total_n[a], sum, "axis {a}: the total is the feet's sum");
        }
        let [x, y, z] = r.total_n;
        assert_eq!(r.resultant_n, (x * x + y * y + z * z).sqrt());
        assert_eq!(r.angle_deg, x.atan2(z).to_degrees());
        assert_eq!(r.weight_n, sim.robot_mass_kg() * GRAVITY_M_S2);
        assert!(r.creep_last_s_m >= 0.0 && r.base_height_m > 0.1);
    }

    #[test]
    fn the_table_lists_every_foot_in_order_then_the_totals() {
        let r = StandReport {
            weight_n: 28.6,
            feet_n: [
                [1.0, 2.0, 7.0],
                [1.5, -2.0, 7.25],
                [0.0, 0.0, 7.5],
                [-0.5, 0.125, 6.875],
            ],
            total_n: [2.0, 0.125, 28.625],
            resultant_n: 28.7,
            angle_deg: 4.0,
            contact_total_n: [0.0, 0.0, 28.6],
            base_height_m: 0.186,
            creep_last_s_m: 0.0002,
        };
        let t = r.table("Table I");
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "Table I");
        for (i, leg) in ["FL", "FR", "BL", "BR"].iter().enumerate() {
            assert!(lines[2 + i].starts_with(leg), "{t}");
        }
        assert!(lines[3].contains("   -2.000"), "{t}");
        assert!(t.contains("Fz = 28.625"), "{t}");
        assert!(
            t.contains("theta = atan(Fx/Fz) = 4.000 deg; weight = 28.600 N"),
            "{t}"
        );
        assert!(t.contains("creep 0.20 mm/s"), "{t}");
    }
}

//! What an episode's world is: terrain, disturbances and randomized dynamics.
//!
//! A scenario plus a seed fixes everything random in an episode: the heightfield heights and the
//! dynamics draws come from [`crate::seed`] streams keyed by that seed.

use serde::{Deserialize, Serialize};

/// The ground.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Terrain {
    /// A flat plane at z = 0.
    Flat,
    /// A plane through the origin rising along +x by `slope_rad` (the robot faces uphill, so
    /// standing on it the GRF resultant leans forward by `slope_rad` in the base frame).
    Incline {
        /// Rise angle along +x (rad).
        slope_rad: f64,
    },
    /// A seeded random heightfield with heights in [0, `max_height_m`], flat around the start
    /// (paper: 0.104 m for training, 0.128 m for adaptability).
    Rough {
        /// Highest terrain point above z = 0 (m).
        max_height_m: f64,
    },
    /// The slope course of Table IV: flat 0–1 m, 8° up to 1.5 m, 8° down to 2 m, flat after.
    Slope,
    /// Ref. [9]'s rough terrain: a seeded heightfield of 2 × 2-vertex blocks at 0.07 m spacing,
    /// heights uniform in [0, `max_height_m`): 0.07 m plateaus with steep slopes between.
    Blocks {
        /// Highest terrain point above z = 0 (m).
        max_height_m: f64,
    },
    /// Ref. [9]'s terrain as PyBullet builds it (`sim_server::terrain`): overlaid fields of
    /// 2 × 2-vertex blocks over a 17.85 m square centred at the start, each with heights
    /// uniform over a range of `height_m` and re-centred on that range (so within ±height_m/2
    /// of z = 0), on a ground plane at z = 0 that hides everything below it.
    Ref9 {
        /// Height range of one field: ref. [9]'s perturbation range times its mesh z scale
        /// (the paper's 0.104 m = 0.065 × 1.6) (m).
        height_m: f64,
    },
}

/// Ref. [9]'s terrain (`spotmicro/heightfield.py`, `spotmicro/spot_gym_env.py`): vertices per
/// side of one field (`numHeightfieldRows = numHeightfieldColumns = 256`)...
pub const REF9_VERTICES: usize = 256;
/// ... and their spacing (m, `meshScale=[.07, .07, …]`): a 17.85 m square patch centred at the
/// start, the ground plane beyond it.
pub const REF9_SPACING_M: f64 = 0.07;

/// A ball launched at the robot's base (paper §V-D: 0.5 kg at 3.5 m/s along +y).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BallLaunch {
    /// Sim time at which the ball is released (s).
    pub time_s: f64,
    /// Ball mass (kg).
    pub mass_kg: f64,
    /// Ball radius (m).
    pub radius_m: f64,
    /// Launch velocity along y (m/s): positive, the ball comes from −y and flies along +y
    /// (the paper's push); negative, it comes from +y along −y. Not 0.
    pub speed_m_s: f64,
    /// Distance from the base at release, on the side the ball comes from (m).
    pub distance_m: f64,
    /// Height of the aim point above the base origin (m, default 0.035: the top edge of the
    /// bundled robot's 0.07 m base, where a side hit tips it most; 0 aims at the centre).
    pub aim_height_m: f64,
}

impl BallLaunch {
    /// Sim time at which the ball reaches the base (s): release plus the flight over
    /// `distance_m` at `speed_m_s`.
    pub fn impact_time_s(&self) -> f64 {
        self.time_s + self.distance_m / self.speed_m_s.abs()
    }

    /// The first field out of its range, with its value and the rule: every field finite,
    /// mass and radius above 0, a speed that is not 0, time and distance not negative.
    pub fn validate(&self) -> Result<(), (&'static str, String, &'static str)> {
        let fields = [
            ("time_s", self.time_s, 0.0, "must be finite and ≥ 0"),
            (
                "mass_kg",
                self.mass_kg,
                f64::MIN_POSITIVE,
                "must be finite and > 0",
            ),
            (
                "radius_m",
                self.radius_m,
                f64::MIN_POSITIVE,
                "must be finite and > 0",
            ),
            ("distance_m", self.distance_m, 0.0, "must be finite and ≥ 0"),
        ];
        for (field, v, min, rule) in fields {
            if !(v.is_finite() && v >= min) {
                return Err((field, v.to_string(), rule));
            }
        }
        if !(self.speed_m_s.is_finite() && self.speed_m_s != 0.0) {
            let v = self.speed_m_s.to_string();
            return Err(("speed_m_s", v, "must be finite and not 0"));
        }
        if !self.aim_height_m.is_finite() {
            let v = self.aim_height_m.to_string();
            return Err(("aim_height_m", v, "must be finite"));
        }
        Ok(())
    }

    /// The side the ball comes from along y in the base's surroundings: −1 (from −y, the
    /// paper's) or +1 (from +y).
    pub fn from_side_y(&self) -> f64 {
        -self.speed_m_s.signum()
    }
}

impl Default for BallLaunch {
    fn default() -> Self {
        Self {
            time_s: 3.0,
            mass_kg: 0.5,
            radius_m: 0.04,
            speed_m_s: 3.5,
            distance_m: 0.4,
            aim_height_m: 0.035,
        }
    }
}

/// Per-episode dynamics randomization (paper §IV: "robot dynamics ... randomized").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsRandomization {
    /// Each link's mass is scaled by a factor drawn uniformly in [1 − s, 1 + s] (default 0.2).
    pub mass_scale: f64,
    /// Ground friction drawn uniformly in this range (default [0.6, 1.0]).
    pub friction_range: [f64; 2],
}

impl Default for DynamicsRandomization {
    fn default() -> Self {
        Self {
            mass_scale: 0.2,
            friction_range: [0.6, 1.0],
        }
    }
}

impl DynamicsRandomization {
    /// The first field out of its range, with its value and the rule: friction finite with
    /// 0 ≤ low ≤ high, mass scale in [0, 1) (a scale of 1 could make a link massless).
    pub fn validate(&self) -> Result<(), (&'static str, String, &'static str)> {
        let [lo, hi] = self.friction_range;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
            return Err((
                "friction_range",
                format!("[{lo}, {hi}]"),
                "must be finite with 0 ≤ low ≤ high",
            ));
        }
        let m = self.mass_scale;
        if !(m.is_finite() && (0.0..1.0).contains(&m)) {
            return Err(("mass_scale", m.to_string(), "must be in [0, 1)"));
        }
        Ok(())
    }
}

/// An episode's world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The ground.
    pub terrain: Terrain,
    /// A ball launched at the robot, if any.
    #[serde(default)]
    pub ball: Option<BallLaunch>,
    /// Randomized dynamics, if any.
    #[serde(default)]
    pub dynamics: Option<DynamicsRandomization>,
}

impl Scenario {
    /// Its name in records and recordings: the terrain, `+ball` with a ball, `+randomized`
    /// with randomized dynamics.
    pub fn name(&self) -> String {
        let mut name = self.terrain.to_string();
        if self.ball.is_some() {
            name += "+ball";
        }
        if self.dynamics.is_some() {
            name += "+randomized";
        }
        name
    }

    /// Flat ground, nothing else.
    pub const fn flat() -> Self {
        Self {
            terrain: Terrain::Flat,
            ball: None,
            dynamics: None,
        }
    }

    /// The given terrain, nothing else.
    pub const fn on(terrain: Terrain) -> Self {
        Self {
            terrain,
            ball: None,
            dynamics: None,
        }
    }
}

/// Every spelling [`Terrain`]'s `FromStr` accepts: the one list that error messages and the
/// binaries' help texts print.
pub const TERRAIN_SPELLINGS: &str =
    "flat, slope, rough:HEIGHT_M, blocks:HEIGHT_M, ref9:HEIGHT_M or incline:DEG";

impl Terrain {
    /// The same terrain with its heights times `k` (rough, blocks and ref9 scale; the others
    /// have no height and give `None`): the adaptability experiment's harder ground.
    pub fn height_scaled(self, k: f64) -> Option<Terrain> {
        match self {
            Terrain::Rough { max_height_m } => Some(Terrain::Rough {
                max_height_m: max_height_m * k,
            }),
            Terrain::Blocks { max_height_m } => Some(Terrain::Blocks {
                max_height_m: max_height_m * k,
            }),
            Terrain::Ref9 { height_m } => Some(Terrain::Ref9 {
                height_m: height_m * k,
            }),
            Terrain::Flat | Terrain::Incline { .. } | Terrain::Slope => None,
        }
    }

    /// Distance from the start to the edge of a terrain of bounded extent along +x (m): ref9's
    /// patch (beyond it only the ground plane is left); `None` for the others.
    pub fn patch_edge_m(self) -> Option<f64> {
        match self {
            Terrain::Ref9 { .. } => Some(0.5 * (REF9_VERTICES - 1) as f64 * REF9_SPACING_M),
            Terrain::Flat
            | Terrain::Incline { .. }
            | Terrain::Rough { .. }
            | Terrain::Slope
            | Terrain::Blocks { .. } => None,
        }
    }

    /// A `--terrain` help text: `what`, then the spellings and their units.
    pub fn help(what: &str) -> String {
        format!("{what}: {TERRAIN_SPELLINGS} (heights in metres, the incline in degrees)")
    }
}

/// A terrain spec on the command line could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("terrain '{spec}': {reason} (expected {})", TERRAIN_SPELLINGS)]
pub struct TerrainParseError {
    /// What was given.
    pub spec: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

/// Highest heightfield accepted (m): ten times the paper's training terrain.
pub const MAX_TERRAIN_HEIGHT_M: f64 = 0.5;
/// Steepest incline accepted (rad): 45°, beyond which the robot slides off any ground.
pub const MAX_INCLINE_RAD: f64 = std::f64::consts::FRAC_PI_4;

impl Terrain {
    /// Whether the sim can build this terrain; the reason when not. Every variant is checked
    /// here (the match has no catch-all, so a new terrain must say what it accepts), and both
    /// the CLI parser and the sim-server's reset use it.
    pub fn validate(&self) -> Result<(), &'static str> {
        match *self {
            Terrain::Flat | Terrain::Slope => Ok(()),
            Terrain::Incline { slope_rad } => {
                if slope_rad.is_finite() && slope_rad.abs() < MAX_INCLINE_RAD {
                    Ok(())
                } else {
                    Err("angle must be below 45 degrees")
                }
            }
            Terrain::Rough { max_height_m }
            | Terrain::Blocks { max_height_m }
            | Terrain::Ref9 {
                height_m: max_height_m,
            } => {
                if max_height_m.is_finite() && (0.0..=MAX_TERRAIN_HEIGHT_M).contains(&max_height_m)
                {
                    Ok(())
                } else {
                    Err("height must be within 0..0.5 m")
                }
            }
        }
    }
}

impl std::str::FromStr for Terrain {
    type Err = TerrainParseError;

    /// `flat`, `slope`, `rough:HEIGHT_M`, `blocks:HEIGHT_M`, `ref9:HEIGHT_M` (metres) or
    /// `incline:DEG` (degrees:
    /// the CLI's unit).
    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let err = |reason| TerrainParseError {
            spec: spec.to_string(),
            reason,
        };
        let (kind, arg) = match spec.split_once(':') {
            Some((k, a)) => (k, Some(a)),
            None => (spec, None),
        };
        let number = |a: Option<&str>| -> Result<f64, TerrainParseError> {
            let a = a.ok_or_else(|| err("missing value after ':'"))?;
            let v: f64 = a.parse().map_err(|_| err("value is not a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err("value is not finite"))
            }
        };
        let terrain = match kind {
            "flat" if arg.is_none() => Terrain::Flat,
            "slope" if arg.is_none() => Terrain::Slope,
            "rough" => Terrain::Rough {
                max_height_m: number(arg)?,
            },
            "blocks" => Terrain::Blocks {
                max_height_m: number(arg)?,
            },
            "ref9" => Terrain::Ref9 {
                height_m: number(arg)?,
            },
            "incline" => Terrain::Incline {
                slope_rad: number(arg)?.to_radians(),
            },
            "flat" | "slope" => return Err(err("takes no value")),
            _ => return Err(err("unknown terrain")),
        };
        terrain.validate().map_err(err)?;
        Ok(terrain)
    }
}

impl std::fmt::Display for Terrain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Terrain::Flat => write!(f, "flat"),
            Terrain::Slope => write!(f, "slope"),
            Terrain::Rough { max_height_m } => write!(f, "rough:{max_height_m}"),
            Terrain::Blocks { max_height_m } => write!(f, "blocks:{max_height_m}"),
            Terrain::Ref9 { height_m } => write!(f, "ref9:{height_m}"),
            Terrain::Incline { slope_rad } => write!(f, "incline:{}", slope_rad.to_degrees()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ball_or_dynamics_out_of_range_is_named() {
        let ball = BallLaunch::default();
        assert_eq!(ball.validate(), Ok(()));
        assert_eq!(ball.from_side_y(), -1.0);
        let from_plus = BallLaunch {
            speed_m_s: -3.5,
            ..ball
        };
        assert_eq!(
            (from_plus.validate(), from_plus.from_side_y()),
            (Ok(()), 1.0)
        );
        assert_eq!(from_plus.impact_time_s(), ball.impact_time_s());
        let still = BallLaunch {
            speed_m_s: 0.0,
            ..ball
        };
        assert_eq!(still.validate().unwrap_err().0, "speed_m_s");
        let massless = BallLaunch {
            mass_kg: 0.0,
            ..ball
        };
        assert_eq!(massless.validate().unwrap_err().0, "mass_kg");
        let d = DynamicsRandomization {
            friction_range: [1.5, 0.8],
            ..DynamicsRandomization::default()
        };
        let (field, value, _) = d.validate().unwrap_err();
        assert_eq!((field, value.as_str()), ("friction_range", "[1.5, 0.8]"));
    }

    #[test]
    fn terrain_specs_round_trip() {
        for s in [
            "flat",
            "slope",
            "rough:0.104",
            "blocks:0.08",
            "ref9:0.104",
            "incline:5",
        ] {
            let t: Terrain = s.parse().unwrap();
            assert_eq!(t.to_string().parse::<Terrain>().unwrap(), t);
        }
        assert_eq!(
            "rough:0.128".parse::<Terrain>().unwrap(),
            Terrain::Rough {
                max_height_m: 0.128
            }
        );
        let e = "rough:abc".parse::<Terrain>().unwrap_err().to_string();
        assert!(e.contains("rough:abc") && e.contains("not a number"), "{e}");
        assert_eq!(
            "ref9:0.104".parse::<Terrain>().unwrap(),
            Terrain::Ref9 { height_m: 0.104 }
        );
        let e = "ref9:0.9".parse::<Terrain>().unwrap_err().to_string();
        assert!(e.contains("ref9:0.9") && e.contains("within"), "{e}");
        assert!("hills".parse::<Terrain>().is_err());
    }
}

//! The compact policy blob: everything a robot needs to run the controller that trained, as
//! plain little-endian numbers with a version and a checksum.
//!
//! | offset | size | content |
//! | --- | --- | --- |
//! | 0 | 4 | magic `QSCB` |
//! | 4 | 2 | format version, u16 ([`BLOB_VERSION`]) |
//! | 6 | 2 | 0 (reserved) |
//! | 8 | 4 | payload length P, u32 |
//! | 12 | P | payload |
//! | 12 + P | 4 | CRC-32 (IEEE 802.3) of bytes 0 .. 12 + P, u32 |
//!
//! The payload, every number an f64 unless said: the observation space code (u8, then 7 zero
//! bytes), `control_dt_s`, the 8 gait fields in [`GaitConfig`] order, the 5 action ranges
//! (clearance, penetration, residual x, y, z), the action pipeline (squash code: 0 clip,
//! 1 tanh; the shape filter's α; the muted steps, an integer), the standing pose `[hip, upper, lower]` (rad),
//! then per leg FL, FR, BL, BR: per joint hip, upper, lower the origin's rotation (9, row-major)
//! and translation (3, m), the axis (3), the lower and upper limits (rad); the foot joint's
//! rotation (9) and translation (3), the foot radius (m); then the normalization's `n` means
//! and `n` divisors, then θ's `14 × n` values row-major. `n` is the space's dimension.
//!
//! Decoding checks the length, magic, version and checksum before reading a number, and the
//! numbers when building the controller, so a corrupt or foreign blob is refused with a
//! [`BlobError`], never read past its end.

use crate::controller::{Controller, ControllerError, NominalStance};
use crate::gait::GaitConfig;
use crate::geometry::{Mat3, Pose, Vec3};
use crate::kinematics::{Joint, LegChain, RobotKinematics, NUM_LEGS};
use crate::observation::{ObservationSpace, MAX_OBS_DIM};
use crate::policy::{ActionScaling, Squash, MAX_THETA, NUM_ACTIONS};
use crate::real::Real;
use core::fmt;

/// The blob's first four bytes.
pub const BLOB_MAGIC: [u8; 4] = *b"QSCB";
/// The format version this build writes and reads.
pub const BLOB_VERSION: u16 = 2;
const HEADER_LEN: usize = 12;
const CHECKSUM_LEN: usize = 4;
/// Numbers per leg: 3 joints × 17 + foot pose 12 + radius 1.
const LEG_VALUES: usize = 3 * 17 + 13;
/// Numbers before the normalization: dt, gait, scaling, stance, legs.
const FIXED_VALUES: usize = 1 + 8 + 5 + 3 + 3 + NUM_LEGS * LEG_VALUES;

/// The bytes of a blob for `space`.
pub const fn blob_len(space: ObservationSpace) -> usize {
    let n = match space {
        ObservationSpace::Imu => 12,
        ObservationSpace::ImuForce => 24,
        ObservationSpace::ImuContacts => 16,
    };
    HEADER_LEN + 8 + 8 * (FIXED_VALUES + 2 * n + NUM_ACTIONS * n) + CHECKSUM_LEN
}

/// The largest blob (the `imu-force` space).
pub const MAX_BLOB_LEN: usize = blob_len(ObservationSpace::ImuForce);

/// Everything the controller is built from, as plain `f64` numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSpec {
    /// The observation space.
    pub space: ObservationSpace,
    /// The control period (s).
    pub control_dt_s: f64,
    /// The gait.
    pub gait: GaitConfig,
    /// The action scaling.
    pub scaling: ActionScaling,
    /// The standing pose `[hip, upper, lower]` (rad): the nominal foot points are its FK.
    pub stand_q_joint: [f64; 3],
    /// The legs' kinematics.
    pub kinematics: RobotKinematics<f64>,
    /// Per-slot means of the normalization (`n` used).
    pub mean: [f64; MAX_OBS_DIM],
    /// Per-slot divisors of the normalization (`n` used).
    pub std: [f64; MAX_OBS_DIM],
    /// θ row-major (`14 × n` used).
    pub theta: [f64; MAX_THETA],
}

impl ControllerSpec {
    /// The controller this spec describes, computing in `R`.
    pub fn controller<R: Real>(&self) -> Result<Controller<R>, ControllerError> {
        let n = self.space.dim();
        let mut c = Controller::new(
            &self.kinematics.cast(),
            self.space,
            &self.gait,
            &self.scaling,
            self.control_dt_s,
            NominalStance::JointAngles(self.stand_q_joint),
        )?;
        c.set_normalization(&self.mean[..n], &self.std[..n])?;
        c.set_theta(&self.theta[..NUM_ACTIONS * n])?;
        Ok(c)
    }

    /// Writes the blob into `out`; returns its length, or `None` if `out` is shorter than
    /// [`blob_len`] of the space.
    pub fn encode(&self, out: &mut [u8]) -> Option<usize> {
        let len = blob_len(self.space);
        let out = out.get_mut(..len)?;
        out.fill(0);
        out[..4].copy_from_slice(&BLOB_MAGIC);
        out[4..6].copy_from_slice(&BLOB_VERSION.to_le_bytes());
        let payload = (len - HEADER_LEN - CHECKSUM_LEN) as u32;
        out[8..12].copy_from_slice(&payload.to_le_bytes());
        out[HEADER_LEN] = self.space.code();
        let mut w = Writer {
            buf: &mut out[..len - CHECKSUM_LEN],
            at: HEADER_LEN + 8,
        };
        self.write_numbers(&mut w);
        let crc = crc32(&out[..len - CHECKSUM_LEN]);
        out[len - CHECKSUM_LEN..].copy_from_slice(&crc.to_le_bytes());
        Some(len)
    }

    fn write_numbers(&self, w: &mut Writer<'_>) {
        let g = &self.gait;
        let s = &self.scaling;
        w.put(self.control_dt_s);
        for v in [
            g.step_length_m,
            g.swing_period_s,
            g.stance_period_s,
            g.clearance_height_m,
            g.penetration_depth_m,
            g.ramp_time_s,
            g.heading_gain_per_s,
            g.max_yaw_rate_rad_s,
            s.clearance_range_m,
            s.penetration_range_m,
        ] {
            w.put(v);
        }
        s.residual_range_m.iter().for_each(|&v| w.put(v));
        w.put(match s.squash {
            Squash::Clip => 0.0,
            Squash::Tanh => 1.0,
        });
        w.put(s.shape_filter_alpha);
        w.put(s.muted_steps as f64);
        self.stand_q_joint.iter().for_each(|&v| w.put(v));
        for leg in &self.kinematics.legs {
            for j in &leg.joints {
                w.pose(&j.origin_f_parent);
                j.axis_f_joint.to_array().iter().for_each(|&v| w.put(v));
                w.put(j.lower_rad);
                w.put(j.upper_rad);
            }
            w.pose(&leg.foot_f_lower);
            w.put(leg.foot_radius_m);
        }
        let n = self.space.dim();
        self.mean[..n].iter().for_each(|&v| w.put(v));
        self.std[..n].iter().for_each(|&v| w.put(v));
        self.theta[..NUM_ACTIONS * n].iter().for_each(|&v| w.put(v));
    }

    /// Reads a blob: length, magic, version and checksum first, then the numbers.
    pub fn decode(blob: &[u8]) -> Result<Self, BlobError> {
        if blob.len() < HEADER_LEN + 8 + CHECKSUM_LEN {
            return Err(BlobError::TooShort { len: blob.len() });
        }
        if blob[..4] != BLOB_MAGIC {
            return Err(BlobError::Magic);
        }
        let version = u16::from_le_bytes([blob[4], blob[5]]);
        if version != BLOB_VERSION {
            return Err(BlobError::Version { found: version });
        }
        let payload = u32::from_le_bytes([blob[8], blob[9], blob[10], blob[11]]) as usize;
        let declared = payload.saturating_add(HEADER_LEN + CHECKSUM_LEN);
        if declared != blob.len() {
            return Err(BlobError::Length {
                declared,
                actual: blob.len(),
            });
        }
        let body = &blob[..blob.len() - CHECKSUM_LEN];
        let tail = &blob[blob.len() - CHECKSUM_LEN..];
        let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
        let computed = crc32(body);
        if stored != computed {
            return Err(BlobError::Checksum { stored, computed });
        }
        let space = ObservationSpace::from_code(blob[HEADER_LEN]).ok_or(BlobError::Space {
            code: blob[HEADER_LEN],
        })?;
        if blob.len() != blob_len(space) {
            return Err(BlobError::Length {
                declared: blob_len(space),
                actual: blob.len(),
            });
        }
        let mut r = Reader {
            buf: body,
            at: HEADER_LEN + 8,
        };
        let control_dt_s = r.get();
        let gait = GaitConfig {
            step_length_m: r.get(),
            swing_period_s: r.get(),
            stance_period_s: r.get(),
            clearance_height_m: r.get(),
            penetration_depth_m: r.get(),
            ramp_time_s: r.get(),
            heading_gain_per_s: r.get(),
            max_yaw_rate_rad_s: r.get(),
        };
        let clearance_range_m = r.get();
        let penetration_range_m = r.get();
        let residual_range_m = [r.get(), r.get(), r.get()];
        let squash = match r.get() {
            0.0 => Squash::Clip,
            1.0 => Squash::Tanh,
            code => {
                return Err(BlobError::Pipeline {
                    field: "squash",
                    value: code,
                })
            }
        };
        let shape_filter_alpha = r.get();
        let muted = r.get();
        // Exact integers up to 2^53 only: anything else was not written by `encode`.
        if !((0.0..=9_007_199_254_740_992.0).contains(&muted) && muted == libm::trunc(muted)) {
            return Err(BlobError::Pipeline {
                field: "muted_steps",
                value: muted,
            });
        }
        let scaling = ActionScaling {
            clearance_range_m,
            penetration_range_m,
            residual_range_m,
            squash,
            shape_filter_alpha,
            muted_steps: muted as u64,
        };
        let stand_q_joint = [r.get(), r.get(), r.get()];
        let legs = core::array::from_fn(|_| {
            let joints = core::array::from_fn(|_| Joint {
                origin_f_parent: r.pose(),
                axis_f_joint: Vec3::new(r.get(), r.get(), r.get()),
                lower_rad: r.get(),
                upper_rad: r.get(),
            });
            LegChain {
                joints,
                foot_f_lower: r.pose(),
                foot_radius_m: r.get(),
            }
        });
        let n = space.dim();
        let mut mean = [0.0; MAX_OBS_DIM];
        let mut std = [1.0; MAX_OBS_DIM];
        let mut theta = [0.0; MAX_THETA];
        mean[..n].iter_mut().for_each(|v| *v = r.get());
        std[..n].iter_mut().for_each(|v| *v = r.get());
        theta[..NUM_ACTIONS * n]
            .iter_mut()
            .for_each(|v| *v = r.get());
        Ok(Self {
            space,
            control_dt_s,
            gait,
            scaling,
            stand_q_joint,
            kinematics: RobotKinematics { legs },
            mean,
            std,
            theta,
        })
    }
}

/// Why a blob is refused.
#[derive(Clone, Debug, PartialEq)]
pub enum BlobError {
    /// Shorter than the smallest blob.
    TooShort {
        /// Bytes given.
        len: usize,
    },
    /// The first four bytes are not `QSCB`: not a quadsim policy blob.
    Magic,
    /// Another format version.
    Version {
        /// The version in the blob.
        found: u16,
    },
    /// The length in the header, or the space's, is not the blob's.
    Length {
        /// The length the blob should have.
        declared: usize,
        /// Its length.
        actual: usize,
    },
    /// The checksum does not match: the blob is corrupt.
    Checksum {
        /// In the blob.
        stored: u32,
        /// Of its bytes.
        computed: u32,
    },
    /// An unknown observation space code.
    Space {
        /// The code.
        code: u8,
    },
    /// A number of the action pipeline is not one `encode` writes.
    Pipeline {
        /// `squash` or `muted_steps`.
        field: &'static str,
        /// The number.
        value: f64,
    },
    /// The numbers do not make a controller.
    Controller(ControllerError),
}

impl fmt::Display for BlobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BlobError::TooShort { len } => write!(f, "policy blob: {len} bytes is too short"),
            BlobError::Magic => f.write_str("policy blob: no QSCB magic (not a quadsim policy blob)"),
            BlobError::Version { found } => write!(
                f,
                "policy blob: format version {found}, this build reads {BLOB_VERSION}"
            ),
            BlobError::Length { declared, actual } => write!(
                f,
                "policy blob: {actual} bytes, its header and space say {declared} (truncated or padded)"
            ),
            BlobError::Checksum { stored, computed } => write!(
                f,
                "policy blob: checksum {stored:08x} stored, {computed:08x} computed (corrupt)"
            ),
            BlobError::Space { code } => write!(f, "policy blob: unknown observation space code {code}"),
            BlobError::Pipeline { field, value } => {
                write!(f, "policy blob: action pipeline {field} = {value} is not valid")
            }
            BlobError::Controller(e) => write!(f, "policy blob: {e}"),
        }
    }
}

impl core::error::Error for BlobError {}

impl From<ControllerError> for BlobError {
    fn from(e: ControllerError) -> Self {
        BlobError::Controller(e)
    }
}

struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn put(&mut self, v: f64) {
        self.buf[self.at..self.at + 8].copy_from_slice(&v.to_le_bytes());
        self.at += 8;
    }
    fn pose(&mut self, p: &Pose<f64>) {
        p.rotation.m.iter().flatten().for_each(|&v| self.put(v));
        p.translation.to_array().iter().for_each(|&v| self.put(v));
    }
}

/// Reads from a buffer whose length was checked against [`blob_len`] before.
struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn get(&mut self) -> f64 {
        let mut b = [0u8; 8];
        if let Some(src) = self.buf.get(self.at..self.at + 8) {
            b.copy_from_slice(src);
        }
        self.at += 8;
        f64::from_le_bytes(b)
    }
    fn pose(&mut self) -> Pose<f64> {
        let mut m = [[0.0; 3]; 3];
        m.iter_mut().flatten().for_each(|v| *v = self.get());
        Pose {
            rotation: Mat3 { m },
            translation: Vec3::new(self.get(), self.get(), self.get()),
        }
    }
}

/// CRC-32 (IEEE 802.3, reflected, as zlib's `crc32`).
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

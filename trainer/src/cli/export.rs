//! `trainer export`: a policy for the robot — the controller core's compact policy blob
//! (`--format bin`), the same bytes as a C array (`--format c`), or a recorded trace's
//! observations and joint targets with its policy's blob (`--format vectors`), which
//! `controller/c-test` runs through the C API and compares bit for bit.

use anyhow::{bail, Context, Result};
use policy_runtime::PolicyFile;
use quadsim_controller::blob::MAX_BLOB_LEN;
use quadsim_controller::{ControllerSpec, Sensors};
use shared_types::cli::CommonArgs;
use shared_types::config::SimConfig;
use shared_types::RobotDescription;
use std::fmt::Write as _;
use std::path::PathBuf;

/// What `trainer export` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// The policy blob: θ, normalization, gait, action scaling and the robot's kinematic
    /// constants, versioned and checksummed (controller/src/blob.rs documents the layout).
    Bin,
    /// The blob as a C source file defining `const uint8_t NAME[]` and `NAME_len`.
    C,
    /// From a trace (`eval --trace`): its policy's blob, then every step's sensor reading
    /// (`QsSensors`, the C struct's bytes) and the joint targets the controller gave for it.
    Vectors,
}

/// `trainer export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// A policy file (formats bin and c), or a trace file (format vectors).
    pub file: PathBuf,
    /// What to write.
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// Output file (default: FILE with the extension .qsc, .c or .qsv).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The C array's name (format c).
    #[arg(long, default_value = "quadsim_policy_blob")]
    pub name: String,
}

/// The vectors file's first bytes and version.
const VECTORS_MAGIC: &[u8; 4] = b"QSCV";
const VECTORS_VERSION: u32 = 1;

/// Writes the export.
pub fn run(
    args: ExportArgs,
    common: &CommonArgs,
    desc: RobotDescription,
    cfg: SimConfig,
) -> Result<()> {
    let name = args.file.display().to_string();
    let (bytes, what) = match args.format {
        ExportFormat::Bin | ExportFormat::C => {
            let policy = PolicyFile::load(&args.file)?;
            let kin = shared_types::kinematics::from_description(&desc);
            let spec = policy.controller_spec(&name, &kin, cfg.control_dt_s)?;
            let blob = encode(&spec);
            let what = format!(
                "{} policy blob, {} bytes ({} robot, control period {} s)",
                spec.space,
                blob.len(),
                desc.name,
                cfg.control_dt_s
            );
            if args.format == ExportFormat::C {
                (
                    c_source(&blob, &args.name, &name, &spec)?.into_bytes(),
                    what,
                )
            } else {
                (blob, what)
            }
        }
        ExportFormat::Vectors => {
            if common.urdf.is_some() || common.config.is_some() {
                bail!(
                    "export --format vectors: a trace carries its robot and config; drop --urdf and --config"
                );
            }
            vectors(&args.file, &name)?
        }
    };
    let ext = match args.format {
        ExportFormat::Bin => "qsc",
        ExportFormat::C => "c",
        ExportFormat::Vectors => "qsv",
    };
    let out = args.out.unwrap_or_else(|| args.file.with_extension(ext));
    rollouts::container::write_atomic(&out, &bytes)
        .with_context(|| format!("writing {}", out.display()))?;
    println!("wrote {what} to {}", out.display());
    Ok(())
}

fn encode(spec: &ControllerSpec) -> Vec<u8> {
    let mut blob = vec![0u8; MAX_BLOB_LEN];
    let len = spec
        .encode(&mut blob)
        .expect("MAX_BLOB_LEN holds every space's blob");
    blob.truncate(len);
    blob
}

fn c_source(blob: &[u8], ident: &str, file: &str, spec: &ControllerSpec) -> Result<String> {
    let valid = ident
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && ident.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid {
        bail!(
            "export --name {ident:?}: not a C identifier (letters, digits, _; not a digit first)"
        );
    }
    let mut s = String::new();
    writeln!(
        s,
        "/* quadsim policy blob (format {}): {} policy exported from {file}, {} bytes.\n   \
         Load with qs_controller_init(mem, len, {ident}, {ident}_len). */",
        quadsim_controller::blob::BLOB_VERSION,
        spec.space,
        blob.len()
    )?;
    writeln!(s, "#include <stddef.h>\n#include <stdint.h>\n")?;
    writeln!(
        s,
        "const uint8_t {ident}[{}] __attribute__((aligned(8))) = {{",
        blob.len()
    )?;
    for row in blob.chunks(16) {
        let cells: Vec<String> = row.iter().map(|b| format!("0x{b:02x}")).collect();
        writeln!(s, "    {},", cells.join(", "))?;
    }
    writeln!(s, "}};\nconst size_t {ident}_len = sizeof {ident};")?;
    Ok(s)
}

/// The trace's policy blob, then per step the reading the controller got and its targets.
/// Step k's reading is the sample after step k − 1 (the reset sample for k = 0, which the trace
/// does not hold: it comes from re-building the episode's sim and resetting it).
fn vectors(path: &std::path::Path, name: &str) -> Result<(Vec<u8>, String)> {
    let trace = rollouts::trace::load(path)?;
    let h = &trace.header;
    let robot = RobotDescription::from_urdf_str(&h.robot_urdf, &h.robot_source)
        .with_context(|| format!("{name}: the trace's robot"))?;
    let policy = PolicyFile::from_json_str(&h.policy_json, name)?;
    let kin = shared_types::kinematics::from_description(&robot);
    let spec = policy.controller_spec(name, &kin, h.sim.control_dt_s)?;
    let (mut sim, _) = rollouts::trace::rebuild(h, name)?;
    let first = shared_types::episode::SimEndpoint::reset(&mut sim, &h.spec)
        .map_err(|e| anyhow::anyhow!("{name}: resetting the trace's sim: {e}"))?;
    let blob = encode(&spec);
    let mut out = Vec::with_capacity(16 + blob.len() + trace.steps.len() * 400);
    out.extend_from_slice(VECTORS_MAGIC);
    out.extend_from_slice(&VECTORS_VERSION.to_le_bytes());
    out.extend_from_slice(&(blob.len() as u32).to_le_bytes());
    out.extend_from_slice(&blob);
    out.extend_from_slice(&(trace.steps.len() as u32).to_le_bytes());
    out.extend_from_slice(&(std::mem::size_of::<Sensors>() as u32).to_le_bytes());
    let mut reading = first.sensors();
    for step in &trace.steps {
        put_sensors(&mut out, &reading);
        step.q_target
            .iter()
            .for_each(|q| out.extend_from_slice(&q.to_le_bytes()));
        reading = step.sample.sensors();
    }
    let what = format!(
        "{} steps of {} policy vectors ({} bytes of blob)",
        trace.steps.len(),
        spec.space,
        blob.len()
    );
    Ok((out, what))
}

/// `Sensors` as the C struct's bytes (repr(C), little-endian, no padding: 288 bytes).
fn put_sensors(out: &mut Vec<u8>, s: &Sensors) {
    out.extend_from_slice(&s.step.to_le_bytes());
    let floats = [s.roll_rad, s.pitch_rad, s.yaw_rad]
        .into_iter()
        .chain(s.omega_f_base)
        .chain(s.alpha_f_base)
        .chain(s.q_joint)
        .chain(s.grf_f_base.into_iter().flatten());
    floats.for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    s.contact
        .iter()
        .for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
}

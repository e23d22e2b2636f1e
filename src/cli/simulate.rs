//! `vicalib simulate`: a simulated dataset directory (INTERFACE.md).
//!
//! The configuration is the default, then the `--config` file laid over it, then the flags.

use super::observability::Measurement;
use super::CliResult;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::Args;
use std::path::PathBuf;
use vicalib_shared::dataset::write_dataset;
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_shared::trajectory::Motion;

/// Simulate IMU, features (and optionally global pose) along a motion or a TUM trajectory.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Motion primitive [default: the config's, `random`].
    #[arg(long, value_name = "M", value_parser = motion_parser(), conflicts_with = "trajectory")]
    motion: Option<Motion>,
    /// TUM trajectory file (`t x y z qx qy qz qw`) to follow instead of a motion.
    #[arg(long, value_name = "TUM.txt")]
    trajectory: Option<PathBuf>,
    /// Duration (s) [default: 40 for a motion, the whole trajectory file].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Seed of every random stream [default: the config's, 0].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64))]
    seed: Option<u64>,
    /// Also simulate global pose measurements (the config's `[global_pose]` settings).
    #[arg(long)]
    global_pose: bool,
    /// What the aiding sensor measures [default: the config's, bearing].
    #[arg(long, value_enum)]
    measurement: Option<Measurement>,
    /// TOML configuration laid over the defaults (see --print-config).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Output dataset directory (created if needed).
    #[arg(long, value_name = "DIR", required_unless_present = "print_config")]
    out: Option<PathBuf>,
    /// Print the full configuration (defaults, --config and flags applied) as TOML, and exit.
    #[arg(long)]
    print_config: bool,
}

/// `--motion` values: the motion names, listed by `--help`.
fn motion_parser() -> impl TypedValueParser<Value = Motion> {
    PossibleValuesParser::new(Motion::ALL.map(Motion::name)).try_map(|name| name.parse::<Motion>())
}

/// Runs `vicalib simulate`.
pub fn run(args: SimulateArgs) -> CliResult {
    let config = configuration(&args)?;
    if args.print_config {
        config.validate().map_err(|e| e.to_string())?;
        print!("{}", config.to_toml());
        return Ok(());
    }
    let out = args.out.ok_or("--out DIR is required")?;
    let dataset = simulate(&config).map_err(|e| e.to_string())?;
    write_dataset(&out, &dataset).map_err(|e| e.to_string())?;
    println!(
        "wrote {}: {} IMU samples, {} frames, {} landmarks, {} global poses",
        out.display(),
        dataset.imu.len(),
        dataset.frames.len(),
        dataset.landmarks.len(),
        dataset.global_poses.len()
    );
    Ok(())
}

/// The defaults, the `--config` file over them, then the flags.
fn configuration(args: &SimulateArgs) -> Result<SimConfig, String> {
    let mut config = match &args.config {
        Some(path) => SimConfig::from_toml_file(path).map_err(|e| e.to_string())?,
        None => SimConfig::default(),
    };
    if let Some(motion) = args.motion {
        config.motion = motion;
        config.trajectory = None;
    }
    if let Some(path) = &args.trajectory {
        config.trajectory = Some(path.clone());
    }
    if let Some(duration) = args.duration {
        config.duration = Some(duration);
    }
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    if args.global_pose {
        config.measure_global_pose = true;
    }
    if let Some(measurement) = args.measurement {
        config.camera.measurement = measurement.into();
    }
    Ok(config)
}

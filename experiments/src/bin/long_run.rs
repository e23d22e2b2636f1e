//! `long-run`: memory and per-step time of an estimator over a long simulated run, streamed.
//!
//! ```text
//! cargo run --release -p vicalib-experiments --bin long-run -- \
//!     --estimator msckf|smoother --minutes 60 [--out long_run_ESTIMATOR.json]
//! ```
//!
//! The random motion of the default simulation (400 Hz IMU, 10 Hz camera, 100 features a frame) is
//! generated one minute at a time along one trajectory of the whole length, and fed through
//! `Msckf::feed_*` or `SmootherStream::feed_*` without holding more than that minute: chunk `k` covers `[60 k, 60 (k + 1)]`
//! s, from seed `k`, its IMU biases starting at the previous chunk's last true biases, its feature
//! ids offset by `k << 32` (so the tracks of one chunk end at its end, as a tracker reset). After
//! every minute the program records VmRSS and VmHWM (`/proc/self/status`), the mean wall and CPU
//! (`/proc/thread-self/schedstat`) time of a camera step (a frame and the IMU up to it, simulation
//! excluded; the smoother's steps are the frames that gave an estimate) over that minute, and what
//! the estimator holds ([`vicalib_filter::msckf::BufferSizes`],
//! [`vicalib_smoother::StreamSizes`]: estimates are moved out every chunk and only counted). The
//! JSON has the record of minutes 1, 10 and 60 (those reached) and of every minute.

use serde::Serialize;
use std::time::Instant;
use vicalib_filter::msckf::BufferSizes;
use vicalib_filter::{Msckf, MsckfConfig, Start};
use vicalib_shared::dataset::{Dataset, Frame};
use vicalib_shared::estimate::EstimateSample;
use vicalib_shared::geometry::rotation_error;
use vicalib_shared::imu::ImuSample;
use vicalib_shared::sim::{simulate_along, ImuBias, SimConfig};
use vicalib_shared::trajectory::{build_motion, Kinematics, Trajectory};
use vicalib_smoother::{SmootherConfig, SmootherStream, StreamSizes};

/// Seconds of data generated and fed at a time.
const CHUNK: f64 = 60.0;

/// The trajectory `inner` seen over `[start, start + length]` only.
struct Window<'a> {
    inner: &'a dyn Trajectory,
    start: f64,
    length: f64,
}

impl Trajectory for Window<'_> {
    fn kinematics(&self, t: f64) -> Kinematics {
        self.inner.kinematics(t)
    }
    fn start(&self) -> f64 {
        self.start
    }
    fn end(&self) -> f64 {
        self.start + self.length
    }
}

#[derive(Clone, Serialize)]
struct Minute {
    minute: usize,
    vm_rss_kb: u64,
    vm_hwm_kb: u64,
    /// Mean wall time of one camera step over this minute (ms): includes waiting for a CPU.
    mean_step_ms: f64,
    /// Mean CPU time of one camera step over this minute (ms): what the filter costs, whatever
    /// the load of the machine.
    mean_step_cpu_ms: f64,
    frames: usize,
    buffers: Buffers,
}

/// What the estimator holds.
#[derive(Clone, Copy, Serialize)]
#[serde(untagged)]
enum Buffers {
    Msckf(BufferSizes),
    Smoother(StreamSizes),
}

/// The estimator being fed.
enum Estimator {
    Msckf(Box<Msckf>),
    Smoother(Box<SmootherStream>),
}

impl Estimator {
    /// The estimator `name` for the data that starts with `data`, from its first true state.
    fn new(name: &str, data: &Dataset) -> Result<Self, String> {
        let g = data.groundtruth[0];
        Ok(if name == "msckf" {
            let start = Start::Known {
                t: g.t,
                imu: g.state,
            };
            let filter = Msckf::new(&MsckfConfig::default(), &data.sensor, start);
            Self::Msckf(Box::new(filter.map_err(|e| e.to_string())?))
        } else {
            let config = &SmootherConfig::default();
            let stream = SmootherStream::new(&data.sensor, config, Some(g));
            Self::Smoother(Box::new(stream.map_err(|e| e.to_string())?))
        })
    }

    fn feed_imu(&mut self, sample: ImuSample) -> Result<(), String> {
        match self {
            Self::Msckf(f) => f.feed_imu(sample).map_err(|e| e.to_string()),
            Self::Smoother(s) => s.feed_imu(sample).map_err(|e| e.to_string()),
        }
    }

    fn feed_frame(&mut self, frame: Frame) -> Result<(), String> {
        match self {
            Self::Msckf(f) => f.feed_frame(frame).map_err(|e| e.to_string()),
            Self::Smoother(s) => s.feed_frame(frame).map_err(|e| e.to_string()),
        }
    }

    fn take_estimates(&mut self) -> Vec<EstimateSample> {
        match self {
            Self::Msckf(f) => f.take_estimates(),
            Self::Smoother(s) => s.take_estimates(),
        }
    }

    /// Camera steps so far: the filter's frames; the smoother's are counted by the caller
    /// (estimates taken).
    fn frames(&self) -> Option<usize> {
        match self {
            Self::Msckf(f) => Some(f.stats().frames),
            Self::Smoother(_) => None,
        }
    }

    fn buffers(&self) -> Buffers {
        match self {
            Self::Msckf(f) => Buffers::Msckf(f.buffer_sizes()),
            Self::Smoother(s) => Buffers::Smoother(s.sizes()),
        }
    }
}

#[derive(Serialize)]
struct Report {
    estimator: &'static str,
    minutes: usize,
    imu_rate_hz: f64,
    camera_rate_hz: f64,
    /// The records of minutes 1, 10 and 60 (those reached).
    checkpoints: Vec<Minute>,
    every_minute: Vec<Minute>,
    estimates: usize,
    final_error: FinalError,
    wall_s: f64,
}

#[derive(Serialize)]
struct FinalError {
    rotation_deg: f64,
    translation_m: f64,
    time_offset_s: f64,
}

/// CPU time of this thread (ns), the first field of `/proc/thread-self/schedstat`.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// `VmRSS` and `VmHWM` of this process (kB).
fn memory() -> (u64, u64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

struct Args {
    estimator: &'static str,
    minutes: usize,
    out: String,
}

fn parse_args() -> Result<Args, String> {
    let mut args = std::env::args().skip(1);
    let (mut estimator, mut minutes, mut out) = (None, None, None);
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--estimator" => estimator = Some(value),
            "--minutes" => {
                minutes = Some(
                    value
                        .parse::<usize>()
                        .ok()
                        .filter(|m| *m > 0)
                        .ok_or(format!(
                            "--minutes: expected a positive integer, found '{value}'"
                        ))?,
                )
            }
            "--out" => out = Some(value),
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    let estimator = match estimator.as_deref() {
        Some("msckf") => "msckf",
        Some("smoother") => "smoother",
        other => {
            return Err(format!(
                "--estimator: expected msckf or smoother, found {other:?}"
            ))
        }
    };
    let minutes = minutes.ok_or("--minutes is required")?;
    Ok(Args {
        estimator,
        minutes,
        out: out.unwrap_or_else(|| format!("long_run_{estimator}.json")),
    })
}

/// The data of chunk `k` along `trajectory`, biases starting at `bias`.
fn chunk(k: usize, trajectory: &dyn Trajectory, bias: ImuBias) -> Dataset {
    let config = SimConfig {
        seed: k as u64,
        duration: Some(CHUNK),
        initial_bias: bias,
        ..SimConfig::default()
    };
    let window = Window {
        inner: trajectory,
        start: trajectory.start() + CHUNK * k as f64,
        length: CHUNK,
    };
    let mut data = simulate_along(&config, &window).expect("the default simulation runs");
    for frame in &mut data.frames {
        for o in &mut frame.observations {
            o.id += (k as u64) << 32;
        }
    }
    data
}

fn run(args: &Args) -> Result<Report, String> {
    let clock = Instant::now();
    let defaults = SimConfig::default();
    let total = CHUNK * args.minutes as f64;
    let trajectory = build_motion(defaults.motion, &defaults.motion_parameters, total)
        .map_err(|e| e.to_string())?;
    let mut estimator: Option<Estimator> = None;
    let (mut last_imu, mut last_frame) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut bias = defaults.initial_bias;
    let (mut every_minute, mut estimates) = (Vec::new(), 0usize);
    let mut last_estimate = None;
    for k in 0..args.minutes {
        let data = chunk(k, &trajectory, bias);
        let filter = match &mut estimator {
            Some(f) => f,
            None => estimator.insert(Estimator::new(args.estimator, &data)?),
        };
        let mut busy = std::time::Duration::ZERO;
        let frames_before = filter.frames();
        let cpu_before = cpu_ns();
        let (imu_from, frame_from) = (last_imu, last_frame);
        let mut frames = data
            .frames
            .iter()
            .filter(|f| f.stamp > frame_from)
            .peekable();
        for sample in data.imu.iter().filter(|s| s.t > imu_from) {
            let step = Instant::now();
            while let Some(frame) = frames.next_if(|f| f.stamp <= sample.t + 1.0) {
                last_frame = frame.stamp;
                filter.feed_frame(frame.clone())?;
            }
            filter.feed_imu(*sample)?;
            busy += step.elapsed();
            last_imu = sample.t;
        }
        for frame in frames {
            last_frame = frame.stamp;
            filter.feed_frame(frame.clone())?;
        }
        let cpu = cpu_ns().saturating_sub(cpu_before);
        if let Some(last) = data.groundtruth.last() {
            bias = ImuBias {
                gyro: last.state.b_g.into(),
                accel: last.state.b_a.into(),
            };
        }
        let taken = filter.take_estimates();
        estimates += taken.len();
        last_estimate = taken.last().copied().or(last_estimate);
        let frames = match (filter.frames(), frames_before) {
            (Some(now), Some(before)) => now - before,
            _ => taken.len(),
        };
        let (vm_rss_kb, vm_hwm_kb) = memory();
        let minute = Minute {
            minute: k + 1,
            vm_rss_kb,
            vm_hwm_kb,
            mean_step_ms: 1e3 * busy.as_secs_f64() / frames.max(1) as f64,
            mean_step_cpu_ms: 1e-6 * cpu as f64 / frames.max(1) as f64,
            frames,
            buffers: filter.buffers(),
        };
        eprintln!(
            "minute {}: RSS {} kB, HWM {} kB, {:.3} ms a step ({:.3} ms CPU), {} frames",
            minute.minute,
            vm_rss_kb,
            vm_hwm_kb,
            minute.mean_step_ms,
            minute.mean_step_cpu_ms,
            frames
        );
        every_minute.push(minute);
    }
    let truth = defaults.calibration_truth;
    let last = last_estimate.ok_or("no estimate")?;
    let c = &last.calibration;
    let final_error = FinalError {
        rotation_deg: rotation_error(&truth.r_ci, &c.r_ci).norm().to_degrees(),
        translation_m: (c.p_ci - truth.p_ci).norm(),
        time_offset_s: c.t_d - truth.t_d,
    };
    let checkpoints = every_minute
        .iter()
        .filter(|m| [1, 10, 60].contains(&m.minute))
        .cloned()
        .collect();
    Ok(Report {
        estimator: args.estimator,
        minutes: args.minutes,
        imu_rate_hz: defaults.imu.rate_hz,
        camera_rate_hz: defaults.camera.rate_hz,
        checkpoints,
        every_minute,
        estimates,
        final_error,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("long-run: {e}");
            std::process::exit(2);
        }
    };
    let report = match run(&args) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("long-run: {e}");
            std::process::exit(1);
        }
    };
    let json = serde_json::to_string_pretty(&report).expect("the report serializes");
    let temporary = format!("{}.partial", args.out);
    let written =
        std::fs::write(&temporary, json).and_then(|()| std::fs::rename(&temporary, &args.out));
    if let Err(e) = written {
        eprintln!("long-run: cannot write {}: {e}", args.out);
        std::process::exit(1);
    }
    eprintln!("long-run: wrote {}", args.out);
}

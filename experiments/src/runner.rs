//! The Monte-Carlo runner: every job in parallel, each finished one written atomically as its own
//! file, so an interrupted sweep resumes where it stopped and loses nothing. A stop request
//! ([`vicalib_shared::interrupt`], set by SIGINT or SIGTERM) is honoured between jobs: no job starts
//! after it, the jobs already running finish and are written, and [`run_jobs`] returns an error.

use crate::job::Job;
use crate::result::JobResult;
use indicatif::{ParallelProgressIterator, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use vicalib_shared::atomic::write_atomic;
use vicalib_shared::interrupt;

/// The folder of job records inside an experiment directory.
pub fn jobs_dir(out: &Path) -> PathBuf {
    out.join("jobs")
}

fn job_path(out: &Path, job: &Job) -> PathBuf {
    jobs_dir(out).join(format!("{}.json", job.key()))
}

/// The record of `job` if a complete one is on disk (a record that does not parse, or names another
/// job, counts as missing and is run again).
pub fn load_result(out: &Path, job: &Job) -> Option<JobResult> {
    let text = std::fs::read_to_string(job_path(out, job)).ok()?;
    serde_json::from_str::<JobResult>(&text)
        .ok()
        .filter(|r| r.job == *job)
}

/// Runs the jobs whose records are missing, in parallel on `threads` threads (all cores when
/// `None`), and returns every job's record in the order of `jobs`.
///
/// Each job is seeded by its own seed only, so the records do not depend on the thread count or
/// the order of completion.
pub fn run_jobs(
    jobs: &[Job],
    out: &Path,
    threads: Option<usize>,
    progress: bool,
    execute: &(dyn Fn(&Job) -> JobResult + Sync),
) -> Result<Vec<JobResult>, String> {
    let dir = jobs_dir(out);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let pending: Vec<Job> = jobs
        .iter()
        .filter(|j| load_result(out, j).is_none())
        .copied()
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| format!("thread pool: {e}"))?;
    let bar = if progress {
        let bar = ProgressBar::new(pending.len() as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} jobs, {elapsed} elapsed, ETA {eta}")
                .map_err(|e| e.to_string())?,
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    pool.install(|| {
        // faer's own parallelism would fight the job-level parallelism (CRATES.md).
        faer::set_global_parallelism(faer::Par::Seq);
        pending
            .par_iter()
            .progress_with(bar.clone())
            .try_for_each(|job| {
                if let Some(signal) = interrupt::requested() {
                    return Err(format!("interrupted by {}", signal.name()));
                }
                let result = execute(job);
                let json = serde_json::to_string(&result).map_err(|e| e.to_string())?;
                let path = job_path(out, job);
                write_atomic(&path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
            })
    })?;
    bar.finish_and_clear();
    jobs.iter()
        .map(|j| load_result(out, j).ok_or_else(|| format!("job {} left no record", j.key())))
        .collect()
}

//! A whole study: the jobs of a scenario (or one shard of them), then its tables and plots; and the
//! merge of shard directories run elsewhere (e.g. as a Slurm job array).

use crate::aggregate::{contrast, ContrastRow};
use crate::consistency::consistency;
use crate::job::{enumerate, Job, Shard};
use crate::pipeline::execute;
use crate::prediction::predicted_observable;
use crate::result::JobResult;
use crate::runner::{jobs_dir, load_result, run_jobs};
use crate::scenario::Scenario;
use crate::tables::{
    consistency_csv, consistency_json, consistency_markdown, contrast_csv, contrast_json,
    contrast_markdown, null_information_csv,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use vicalib_shared::atomic::write_atomic;
use vicalib_shared::interrupt;

/// How to run a study.
#[derive(Clone, Copy, Debug)]
pub struct StudyOptions {
    /// Seeds per cell; the scenario's `runs` when `None`.
    pub runs: Option<u32>,
    pub shard: Shard,
    /// Worker threads; all cores when `None`.
    pub threads: Option<usize>,
    pub progress: bool,
}

/// `manifest.json`: what an experiment directory holds and whether it is complete.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub scenario: Scenario,
    pub runs: u32,
    /// `I/N`.
    pub shard: String,
    /// Jobs of this directory's shard.
    pub jobs: usize,
    /// True once every job of the shard has its record and, for a whole study, the tables are
    /// written. An interrupted run leaves `false` here: its job records are valid, the rest is not
    /// there yet, and running the same command again resumes.
    pub complete: bool,
    /// The signal that stopped the run (`SIGINT`, `SIGTERM`), when one did: the directory then holds
    /// the records of the jobs finished before it and no tables.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<String>,
}

const MANIFEST: &str = "manifest.json";

fn write_manifest(out: &Path, m: &Manifest) -> Result<(), String> {
    let json = serde_json::to_string_pretty(m).map_err(|e| e.to_string())? + "\n";
    let path = out.join(MANIFEST);
    write_atomic(&path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

fn read_manifest(dir: &Path) -> Result<Manifest, String> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Runs a study (or one shard of it) into `out`. For a whole study returns the contrast rows, after
/// writing the tables and plots; for a shard returns `None` (use [`merge`]).
pub fn run_study(
    scenario: &Scenario,
    out: &Path,
    options: &StudyOptions,
) -> Result<Option<Vec<ContrastRow>>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let runs = options.runs.unwrap_or(scenario.runs);
    if runs == 0 {
        return Err("--runs: expected at least 1".into());
    }
    if let Ok(existing) = read_manifest(out) {
        if existing.scenario != *scenario || existing.runs != runs {
            return Err(format!(
                "{} holds another study ('{}' with {} runs): choose another --out",
                out.display(),
                existing.scenario.name,
                existing.runs
            ));
        }
    }
    let selected = options.shard.select(&enumerate(scenario, runs));
    let mut manifest = Manifest {
        scenario: scenario.clone(),
        runs,
        shard: options.shard.to_string(),
        jobs: selected.len(),
        complete: false,
        interrupted: None,
    };
    write_manifest(out, &manifest)?;
    let results = run_jobs(
        &selected,
        out,
        options.threads,
        options.progress,
        &|job: &Job| execute(scenario, job),
    )
    .or_else(|error| {
        if let Some(signal) = interrupt::requested() {
            manifest.interrupted = Some(signal.name());
            write_manifest(out, &manifest)?;
        }
        Err(error)
    })?;
    let rows = if options.shard == Shard::ALL {
        Some(write_report(&results, out)?)
    } else {
        None
    };
    manifest.complete = true;
    write_manifest(out, &manifest)?;
    Ok(rows)
}

/// Writes `contrast.{json,csv,md}`, `consistency.{json,csv,md}`, `null-information.csv` and
/// `plots/` for the records of a whole study.
pub fn write_report(results: &[JobResult], out: &Path) -> Result<Vec<ContrastRow>, String> {
    let rows = contrast(results, &predicted_observable);
    let write = |name: &str, text: String| {
        let path = out.join(name);
        write_atomic(&path, text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
    };
    write("contrast.json", contrast_json(&rows))?;
    write("contrast.csv", contrast_csv(&rows))?;
    write("contrast.md", contrast_markdown(&rows))?;
    let cells = consistency(results);
    write("consistency.json", consistency_json(&cells))?;
    write("consistency.csv", consistency_csv(&cells))?;
    write("null-information.csv", null_information_csv(&cells))?;
    write("consistency.md", consistency_markdown(&cells))?;
    crate::plots::write_plots(results, &out.join("plots"))?;
    Ok(rows)
}

/// Joins shard directories of one study into `out` and writes its report. Every job of the study
/// must have a record in one of the shards.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<Vec<ContrastRow>, String> {
    let first = shards
        .first()
        .ok_or("merge: name at least one shard directory")?;
    let manifest = read_manifest(first)?;
    for dir in &shards[1..] {
        let m = read_manifest(dir)?;
        if m.scenario != manifest.scenario || m.runs != manifest.runs {
            return Err(format!(
                "{} is a shard of another study than {}",
                dir.display(),
                first.display()
            ));
        }
    }
    let jobs = enumerate(&manifest.scenario, manifest.runs);
    let mut results = Vec::with_capacity(jobs.len());
    let mut missing = Vec::new();
    for job in &jobs {
        match shards.iter().find_map(|d| load_result(d, job)) {
            Some(r) => results.push(r),
            None => missing.push(job.key()),
        }
    }
    if !missing.is_empty() {
        return Err(format!(
            "merge: {} of {} jobs have no record (first: {})",
            missing.len(),
            jobs.len(),
            missing[0]
        ));
    }
    std::fs::create_dir_all(jobs_dir(out)).map_err(|e| format!("{}: {e}", out.display()))?;
    for r in &results {
        let path = jobs_dir(out).join(format!("{}.json", r.job.key()));
        let json = serde_json::to_string(r).map_err(|e| e.to_string())?;
        write_atomic(&path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let rows = write_report(&results, out)?;
    write_manifest(
        out,
        &Manifest {
            scenario: manifest.scenario,
            runs: manifest.runs,
            shard: "1/1".into(),
            jobs: jobs.len(),
            complete: true,
            interrupted: None,
        },
    )?;
    Ok(rows)
}

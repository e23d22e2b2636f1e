//! Jobs: one (motion, sensing, estimator, seed) each, in a fixed order, and shards of them.

use crate::scenario::{EstimatorKind, Scenario, Sensing};
use serde::{Deserialize, Serialize};
use std::str::FromStr;
use vicalib_shared::trajectory::Motion;

/// One simulated run of one estimator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Job {
    pub motion: Motion,
    pub sensing: Sensing,
    pub estimator: EstimatorKind,
    pub seed: u64,
}

impl Job {
    /// A file-name-safe identity, unique within a scenario: `random.local.msckf.s0003`.
    pub fn key(&self) -> String {
        let sensing = match self.sensing {
            Sensing::Local => "local",
            Sensing::LocalGlobal => "global",
        };
        format!(
            "{}.{}.{}.s{:04}",
            self.motion, sensing, self.estimator, self.seed
        )
    }
}

/// All jobs of a scenario with `runs` seeds each, ordered motion, sensing, estimator, seed.
pub fn enumerate(scenario: &Scenario, runs: u32) -> Vec<Job> {
    let mut jobs = Vec::new();
    for &motion in &scenario.motions {
        for &sensing in &scenario.sensing {
            for &estimator in &scenario.estimators {
                for k in 0..u64::from(runs) {
                    jobs.push(Job {
                        motion,
                        sensing,
                        estimator,
                        seed: scenario.first_seed + k,
                    });
                }
            }
        }
    }
    jobs
}

/// Slice `index` (1-based) of `count`: job `j` belongs to it when `j % count == index - 1`, so every
/// shard gets a mix of motions and estimators and the shards partition the jobs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    pub fn select(&self, jobs: &[Job]) -> Vec<Job> {
        jobs.iter()
            .enumerate()
            .filter(|(j, _)| j % self.count == self.index - 1)
            .map(|(_, job)| *job)
            .collect()
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;
    /// `I/N` with `1 <= I <= N` (as a Slurm array `--array=1-N` numbers its tasks).
    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("shard '{s}': expected I/N with 1 <= I <= N, e.g. 2/8");
        let (i, n) = s.split_once('/').ok_or_else(err)?;
        let index: usize = i.trim().parse().map_err(|_| err())?;
        let count: usize = n.trim().parse().map_err(|_| err())?;
        if count == 0 || index == 0 || index > count {
            return Err(err());
        }
        Ok(Self { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_jobs() {
        let scenario = Scenario::load("compare").unwrap();
        let jobs = enumerate(&scenario, 3);
        assert_eq!(jobs.len(), 8 * 2 * 2 * 3);
        let mut seen: Vec<Job> = (1..=5)
            .flat_map(|i| Shard { index: i, count: 5 }.select(&jobs))
            .collect();
        seen.sort();
        let mut all = jobs.clone();
        all.sort();
        assert_eq!(seen, all);
        let keys: std::collections::BTreeSet<_> = jobs.iter().map(Job::key).collect();
        assert_eq!(keys.len(), jobs.len());
    }

    #[test]
    fn shard_syntax() {
        assert_eq!(
            "2/8".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 8 }
        );
        for bad in ["0/8", "9/8", "2", "a/b", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}

//! Scenarios: which motions, sensing cases, estimators, seeds and overrides a study runs.
//!
//! A scenario is a TOML file; the built-in ones ship in `experiments/scenarios/` and are compiled in,
//! so `vicalib experiment compare` works from any directory. Overrides are merged key by key onto the
//! default simulation config (`[simulation]`) and estimator configs (`[msckf]`, `[smoother]`).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use std::str::FromStr;
use vicalib_shared::dataset::{read_text, toml_error};
use vicalib_shared::trajectory::Motion;

/// The sensing cases of the paper: aiding-sensor features alone, or with global pose (Lemma 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Sensing {
    #[serde(rename = "local")]
    Local,
    #[serde(rename = "local+global")]
    LocalGlobal,
}

impl Sensing {
    pub fn name(self) -> &'static str {
        match self {
            Self::Local => "local",
            Self::LocalGlobal => "local+global",
        }
    }

    /// Whether global pose measurements are simulated and used.
    pub fn global_pose(self) -> bool {
        self == Self::LocalGlobal
    }
}

/// The two estimators contrasted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    Msckf,
    Smoother,
}

impl EstimatorKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Msckf => "msckf",
            Self::Smoother => "smoother",
        }
    }
}

impl fmt::Display for EstimatorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EstimatorKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "msckf" => Ok(Self::Msckf),
            "smoother" => Ok(Self::Smoother),
            _ => Err(format!(
                "unknown estimator '{s}': expected msckf or smoother"
            )),
        }
    }
}

/// A study, as read from its TOML file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub motions: Vec<Motion>,
    pub sensing: Vec<Sensing>,
    pub estimators: Vec<EstimatorKind>,
    /// Seeds per (motion, sensing, estimator); `--runs` overrides it.
    pub runs: u32,
    /// Seeds are `first_seed .. first_seed + runs`.
    #[serde(default = "one")]
    pub first_seed: u64,
    /// Simulated duration of each run (s).
    pub duration: f64,
    /// Overrides of the simulation config, merged key by key.
    #[serde(default = "empty_table")]
    pub simulation: toml::Table,
    /// Overrides of the MSCKF config.
    #[serde(default = "empty_table")]
    pub msckf: toml::Table,
    /// Overrides of the smoother config.
    #[serde(default = "empty_table")]
    pub smoother: toml::Table,
}

fn one() -> u64 {
    1
}

fn empty_table() -> toml::Table {
    toml::Table::new()
}

/// The scenarios compiled into the binary, by name.
pub const BUILT_IN: [(&str, &str); 3] = [
    ("compare", include_str!("../scenarios/compare.toml")),
    ("paper-sim", include_str!("../scenarios/paper-sim.toml")),
    ("td-zero", include_str!("../scenarios/td-zero.toml")),
];

impl Scenario {
    /// Parses a scenario; `origin` names the file in errors, which are one line: the line and key
    /// of a TOML error, the key of a bad value. The `[simulation]`, `[msckf]` and `[smoother]`
    /// overrides are checked here too, so that a misspelt key stops the study before its first job
    /// rather than failing every job.
    pub fn parse(text: &str, origin: &str) -> Result<Self, String> {
        let s: Self = toml::from_str(text)
            .map_err(|e| toml_error(Path::new(origin), text, &e).to_string())?;
        s.validate().map_err(|e| format!("{origin}: {e}"))?;
        s.check_overrides().map_err(|e| format!("{origin}: {e}"))?;
        Ok(s)
    }

    /// The overrides laid over the defaults, as the jobs will (`crate::pipeline`).
    fn check_overrides(&self) -> Result<(), String> {
        let first = crate::job::enumerate(self, 1)[0];
        crate::pipeline::simulation_config(self, &first)?;
        self.msckf
            .clone()
            .try_into::<vicalib_filter::MsckfConfig>()
            .map_err(|e| format!("[msckf]: {}", e.to_string().trim_end()))?;
        self.smoother
            .clone()
            .try_into::<vicalib_smoother::SmootherConfig>()
            .map_err(|e| format!("[smoother]: {}", e.to_string().trim_end()))?;
        Ok(())
    }

    /// A built-in scenario by name, or else a scenario file at that path.
    pub fn load(name_or_path: &str) -> Result<Self, String> {
        if let Some((name, text)) = BUILT_IN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(text, &format!("built-in scenario '{name}'"));
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            let names: Vec<_> = BUILT_IN.iter().map(|(n, _)| *n).collect();
            return Err(format!(
                "'{name_or_path}' is neither a built-in scenario ({}) nor a file",
                names.join(", ")
            ));
        }
        let text = read_text(path).map_err(|e| e.to_string())?;
        Self::parse(&text, &path.display().to_string())
    }

    fn validate(&self) -> Result<(), String> {
        if self.motions.is_empty() || self.sensing.is_empty() || self.estimators.is_empty() {
            return Err("motions, sensing and estimators must each name at least one entry".into());
        }
        if self.runs == 0 {
            return Err("key 'runs': expected at least 1".into());
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(format!(
                "key 'duration': expected a positive number of seconds, found {}",
                self.duration
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_scenarios_parse() {
        for (name, _) in BUILT_IN {
            let s = Scenario::load(name).unwrap();
            assert_eq!(s.name, name);
        }
        let compare = Scenario::load("compare").unwrap();
        assert_eq!(compare.motions.len(), Motion::ALL.len());
        assert_eq!(
            compare.estimators,
            vec![EstimatorKind::Msckf, EstimatorKind::Smoother]
        );
    }

    #[test]
    fn errors_name_the_origin_and_the_key() {
        let e = Scenario::parse("name = 'x'\nmotions = ['wobble']", "my.toml").unwrap_err();
        assert!(e.starts_with("my.toml:") && e.contains("wobble"), "{e}");
        let base = "name='x'\nmotions=['random']\nsensing=['local']\nestimators=['msckf']\n";
        let e = Scenario::parse(&format!("{base}runs=0\nduration=1.0"), "a.toml").unwrap_err();
        assert!(e.contains("'runs'"), "{e}");
        let e =
            Scenario::parse(&format!("{base}runs=1\nduration=1.0\nspeed=2"), "a.toml").unwrap_err();
        assert!(e.contains("speed"), "{e}");
        let e = Scenario::parse(
            &format!("{base}runs=1\nduration=1.0\n[msckf]\nwindw=3"),
            "a.toml",
        )
        .unwrap_err();
        assert!(e.contains("[msckf]") && e.contains("windw"), "{e}");
        let e = Scenario::parse(
            &format!("{base}runs=1\nduration=1.0\n[simulation]\nsed=3"),
            "a.toml",
        )
        .unwrap_err();
        assert!(e.contains("sed") && !e.contains('\n'), "{e}");
        assert!(Scenario::load("no-such-scenario")
            .unwrap_err()
            .contains("compare"));
    }
}

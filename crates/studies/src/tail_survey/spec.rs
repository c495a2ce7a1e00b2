//! The inputs of a tail survey ([`SurveySpec`]: the flags of `granular
//! tail-survey`, with their defaults) and the plan they make: the cases to
//! run and the seeds of the seed-scatter checks ([`SurveyPlan`]).

use super::{cases, SurveyCase, SurveyPreset};
use granular_kinetics::ParameterError;
use serde::{Deserialize, Serialize};

/// Every input of a tail survey; the one home of their defaults
/// ([`SurveySpec::DEFAULT`]) and, through [`SurveySpec::plan`], of their
/// validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurveySpec {
    /// How deep and long each case runs.
    pub preset: SurveyPreset,
    /// Seed of the first run (each case uses it; the seed-scatter runs the
    /// next ones).
    pub seed: u64,
    /// Only these cases (their names; empty: all of the preset's).
    pub cases: Vec<String>,
    /// Extra independent seeds of the scatter cases (0, or ≥ 2).
    pub scatter_seeds: u64,
    /// The cases checked by seed scatter (their names).
    pub scatter_cases: Vec<String>,
}

impl SurveySpec {
    /// The defaults: the standard preset, seed 1, every case, no seed
    /// scatter.
    pub const DEFAULT: SurveySpec = SurveySpec {
        preset: SurveyPreset::Standard,
        seed: 1,
        cases: Vec::new(),
        scatter_seeds: 0,
        scatter_cases: Vec::new(),
    };

    /// The cases to run and the seed-scatter checks (an unknown case name
    /// is refused with the names of the preset's cases).
    pub fn plan(&self) -> Result<SurveyPlan, ParameterError> {
        let all = cases(self.preset);
        let chosen = select(&all, &self.cases, "cases")?;
        let scatter_cases = select(&all, &self.scatter_cases, "scatter-cases")?;
        if self.scatter_seeds == 1 {
            return Err(ParameterError::out_of_range(
                "scatter-seeds",
                1,
                "0 (none) or at least 2 seeds: a scatter needs two",
            ));
        }
        let seeds: Vec<u64> = (1..=self.scatter_seeds).map(|s| self.seed + s).collect();
        Ok(SurveyPlan {
            preset: self.preset,
            seed: self.seed,
            cases: chosen,
            scatter: if seeds.len() >= 2 {
                scatter_cases
                    .into_iter()
                    .map(|c| (c, seeds.clone()))
                    .collect()
            } else {
                Vec::new()
            },
        })
    }
}

impl Default for SurveySpec {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What a survey runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SurveyPlan {
    /// The preset.
    pub preset: SurveyPreset,
    /// The seed of the cases.
    pub seed: u64,
    /// The cases, in order.
    pub cases: Vec<SurveyCase>,
    /// The seed-scatter checks: each case with its extra seeds.
    pub scatter: Vec<(SurveyCase, Vec<u64>)>,
}

/// The cases named in `names` (all with an empty list).
fn select(
    all: &[SurveyCase],
    names: &[String],
    what: &'static str,
) -> Result<Vec<SurveyCase>, ParameterError> {
    if names.is_empty() {
        return Ok(all.to_vec());
    }
    names
        .iter()
        .map(|n| {
            all.iter().find(|c| &c.name() == n).copied().ok_or_else(|| {
                ParameterError::out_of_range(
                    what,
                    n,
                    format!(
                        "one of the cases {}",
                        all.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
                    ),
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_select_cases_and_refuse_unknown_ones() {
        let p = SurveySpec::DEFAULT.plan().unwrap();
        assert_eq!(p.cases.len(), 18);
        assert!(p.scatter.is_empty());
        let s = SurveySpec {
            preset: SurveyPreset::Quick,
            cases: vec!["imm-d3-r0.5".into()],
            scatter_seeds: 2,
            scatter_cases: vec!["hs-d3-r0.5".into()],
            ..SurveySpec::DEFAULT
        };
        let p = s.plan().unwrap();
        assert_eq!(p.cases.len(), 1);
        assert_eq!(p.scatter[0].1, vec![2, 3]);
        let bad = SurveySpec {
            cases: vec!["hs-d4".into()],
            ..SurveySpec::DEFAULT
        };
        let e = bad.plan().unwrap_err().to_string();
        assert!(e.contains("hs-d4") && e.contains("hs-d3-r0.5"), "{e}");
        let one = SurveySpec {
            scatter_seeds: 1,
            ..SurveySpec::DEFAULT
        };
        assert!(one
            .plan()
            .unwrap_err()
            .to_string()
            .contains("scatter-seeds"));
    }
}

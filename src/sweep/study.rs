//! A sweep file's `[study]` table: the question declared before the runs (evaluated by
//! `experiments::study`).

use serde::{Deserialize, Serialize};

/// A sweep's pre-declared question (the sweep file's `[study]` table): which metric, which
/// arms against which baseline, which test at which level, corrected over which family.
/// `pgae report` reports its outcome first, in words, and everything else as exploratory.
///
/// ```toml
/// [study]
/// hypothesis = "each ε < T gives a higher final return than ε = T"
/// metric = "final_return"    # final_return | eval_return | win_rate | eval_win_rate |
///                            # steps_to_win_rate_50 | steps_to_win_rate_90, or a list of them
/// compare = "partial"        # the grid key whose values are the arms
/// baseline = "T"             # the arm every other is compared with ("T": ε = T)
/// test = "paired_t"          # paired_t | wilcoxon (seed-matched) | welch (unpaired)
/// alpha = 0.05
/// correction = "holm"        # over every comparison of the study: holm | none
/// ```
///
/// A factorial study names its comparisons instead of one baseline, and may add an
/// interaction: the difference of one pair's difference between two levels of another grid
/// key, seed-matched (`(arm − baseline | key = a) − (arm − baseline | key = b)`):
///
/// ```toml
/// [study]
/// hypothesis = "…"
/// compare = "variant"
/// pairs = [["partial256", "plain512"], ["partial256", "plain256"]]   # [arm, baseline], each in every context
/// interaction = { key = "bootstrap", levels = ["zero", "value"], pair = ["partial256", "plain512"] }
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    pub hypothesis: String,
    /// One metric, or several (written as a list): each arm is compared on each, and the
    /// correction runs over all of those comparisons together.
    #[serde(
        default = "Study::default_metric",
        deserialize_with = "one_or_many",
        serialize_with = "as_many"
    )]
    pub metric: Vec<StudyMetric>,
    #[serde(default = "Study::default_compare")]
    pub compare: String,
    #[serde(default = "Study::default_baseline")]
    pub baseline: String,
    #[serde(default = "Study::default_test")]
    pub test: StudyTest,
    #[serde(default = "Study::default_alpha")]
    pub alpha: f64,
    #[serde(default = "Study::default_correction")]
    pub correction: Correction,
    /// The comparisons as `[arm, baseline]` pairs (then `baseline` is not used); empty: every
    /// arm against `baseline`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pairs: Vec<[String; 2]>,
    /// A declared interaction, tested per environment with the study's paired test.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interaction: Option<Interaction>,
}

/// `(pair | key = levels[0]) − (pair | key = levels[1])`: how much one comparison's
/// difference changes between two levels of another grid key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interaction {
    pub key: String,
    pub levels: [String; 2],
    /// `[arm, baseline]`.
    pub pair: [String; 2],
}

/// What a study compares per run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StudyMetric {
    /// Mean return of the last 20 training episodes.
    FinalReturn,
    /// Mean return of `pgae sweep eval`'s deterministic episodes (`eval.json`).
    EvalReturn,
    /// Games won of the last 100 at the run's end (envs with games).
    WinRate,
    /// Games won of the games against the run's own opponent in `eval-vs.json` (`pgae sweep
    /// eval --vs`; a tie is not a win): the end-of-run win rate over fresh games.
    EvalWinRate,
    /// Env steps until the training win rate over the last 100 games first reached 0.5
    /// (counted once 100 games were played); a run that never reached it counts at its last
    /// step (censored: a lower bound, said in the report).
    #[serde(rename = "steps_to_win_rate_50")]
    StepsToWinRate50,
    /// The same for 0.9.
    #[serde(rename = "steps_to_win_rate_90")]
    StepsToWinRate90,
}

impl StudyMetric {
    /// The threshold of a steps-to-win-rate metric.
    pub fn win_threshold(self) -> Option<f64> {
        match self {
            StudyMetric::StepsToWinRate50 => Some(0.5),
            StudyMetric::StepsToWinRate90 => Some(0.9),
            _ => None,
        }
    }

    /// Decimals a difference in this metric is printed with: two for a proportion (so that a
    /// win-rate difference of 0.01 does not print as +0.0), none for a step count, one for
    /// a return.
    pub fn decimals(self) -> usize {
        match self {
            StudyMetric::WinRate | StudyMetric::EvalWinRate => 2,
            StudyMetric::StepsToWinRate50 | StudyMetric::StepsToWinRate90 => 0,
            StudyMetric::FinalReturn | StudyMetric::EvalReturn => 1,
        }
    }

    /// The name a sweep file gives it (`final_return`, …): its serde name, so the two agree.
    pub fn name(self) -> String {
        serde_json::to_value(self)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }
}

/// A metric as one name or a list of names.
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<StudyMetric>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(StudyMetric),
        Many(Vec<StudyMetric>),
    }
    match OneOrMany::deserialize(d) {
        Ok(OneOrMany::One(m)) => Ok(vec![m]),
        Ok(OneOrMany::Many(v)) if !v.is_empty() => Ok(v),
        Ok(OneOrMany::Many(_)) => Err(serde::de::Error::custom(
            "metric = []: name at least one metric",
        )),
        Err(_) => Err(serde::de::Error::custom(
            "metric: give one of final_return, eval_return, win_rate, eval_win_rate, \
             steps_to_win_rate_50, steps_to_win_rate_90, or a list of them",
        )),
    }
}

fn as_many<S: serde::Serializer>(m: &[StudyMetric], s: S) -> Result<S::Ok, S::Error> {
    m.serialize(s)
}

/// The pre-declared test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StudyTest {
    /// Paired t-test over seed-matched pairs.
    PairedT,
    /// Wilcoxon's signed-rank test over seed-matched pairs.
    Wilcoxon,
    /// Welch's unequal-variance t-test (unpaired).
    Welch,
}

/// The multiple-comparison correction over the study's family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Correction {
    Holm,
    None,
}

impl Study {
    fn default_metric() -> Vec<StudyMetric> {
        vec![StudyMetric::FinalReturn]
    }
    fn default_compare() -> String {
        "partial".into()
    }
    fn default_baseline() -> String {
        "T".into()
    }
    fn default_test() -> StudyTest {
        StudyTest::PairedT
    }
    fn default_alpha() -> f64 {
        0.05
    }
    fn default_correction() -> Correction {
        Correction::Holm
    }

    pub(super) fn parse(table: &toml::Table) -> Result<Option<Study>, String> {
        let Some(v) = table.get("study") else {
            return Ok(None);
        };
        let study: Study = v.clone().try_into().map_err(|e: toml::de::Error| {
            format!(
                "[study]: {e} (fields: hypothesis, metric = final_return|eval_return|win_rate|\
                 eval_win_rate|steps_to_win_rate_50|steps_to_win_rate_90 or a list, \
                 compare, baseline, test = paired_t|wilcoxon|welch, alpha, correction = holm|none, \
                 pairs = [[arm, baseline], …], interaction = {{ key, levels = [a, b], pair = [arm, baseline] }})"
            )
        })?;
        if !(study.alpha > 0.0 && study.alpha < 1.0) {
            return Err(format!(
                "[study] alpha = {} must lie in (0, 1)",
                study.alpha
            ));
        }
        if let Some(i) = &study.interaction {
            if i.key == study.compare || i.key == "seed" {
                return Err(format!(
                    "[study] interaction.key = \"{}\": name another grid key than `compare` and `seed`",
                    i.key
                ));
            }
            if !table.contains_key(&i.key) {
                return Err(format!(
                    "[study] interaction.key = \"{}\" is not a key of the sweep file: name the key whose two levels are compared",
                    i.key
                ));
            }
            if study.test == StudyTest::Welch {
                return Err("[study] interaction needs a seed-matched test: test = \"paired_t\" or \"wilcoxon\"".into());
            }
            if i.levels[0] == i.levels[1] || i.pair[0] == i.pair[1] {
                return Err("[study] interaction: its two levels, and its pair's arm and baseline, must differ".into());
            }
        }
        if let Some(p) = study.pairs.iter().find(|p| p[0] == p[1]) {
            return Err(format!(
                "[study] pairs: [\"{}\", \"{}\"] compares an arm with itself",
                p[0], p[1]
            ));
        }
        if study.compare != "partial" && !table.contains_key(&study.compare) {
            return Err(format!(
                "[study] compare = \"{}\" is not a key of the sweep file: name the key whose values are the arms",
                study.compare
            ));
        }
        Ok(Some(study))
    }
}

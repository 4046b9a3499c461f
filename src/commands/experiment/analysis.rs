//! The analysis of Section 7.2.1, scenario by scenario, and its report (Tables 7.1-7.3).
//!
//! Non-parametric (Section 7.2.1.1, after Butler and David): pair probabilities and total scores
//! (eqs. 7.2-7.3), P1, P2, Po (eq. 7.7), the statistic D_n with its chi-square p-value
//! (eqs. 7.4-7.6), and the multiple-comparison range test (eqs. 7.8-7.12). Parametric
//! (Section 7.2.1.2): the extended Bradley-Terry model, see [`bradley_terry`](super::bradley_terry).
//!
//! Everything is for t_c conditions: the thesis's four (t_c = 4), or those a plan lists (any two
//! or more of N, F, Omega, C, MPC). The studentized range W_{t_c, alpha} is computed for the t_c
//! at hand ([`studentized_range`](super::studentized_range)), the chi-square tests take their
//! degrees of freedom from t_c, and the tables have one column a condition.

use std::path::Path;

use serde::ser::{Serialize, SerializeMap, SerializeSeq, Serializer};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::error::{Error, InputError};

use super::bradley_terry::{self, Analysis, ModelFit, PairCounts};
use super::results::{read_results, ResultRow, Verdict};
use super::{list_conditions, studentized_range, thesis_scenario, Condition};

/// The significance levels of the range test (Section 7.2.1.1).
pub const LEVELS: [f64; 2] = [0.05, 0.10];

/// The range test at one level (eqs. 7.8-7.12).
#[derive(Debug, Clone, PartialEq)]
pub struct RangeTest {
    pub level: f64,
    /// W_{t_c, alpha}, the studentized range for infinite DOF.
    pub w: f64,
    /// R* of eq. 7.10, rounded to the nearest 0.5 (eq. 7.12).
    pub r_star: f64,
    /// R+ = n (t_c - 1) - n / 2 (eq. 7.9).
    pub r_plus: f64,
    /// R- = min(R*, R+) (eq. 7.8): the critical range of the scores.
    pub critical_range: f64,
    /// The pairs whose scores differ by at least R-, better condition first.
    pub differing: Vec<(Condition, Condition)>,
}

/// The difference of two total scores and the range-test probability of one at least as large.
#[derive(Debug, Clone, PartialEq)]
pub struct PairDifference {
    pub better: Condition,
    pub worse: Condition,
    pub difference: f64,
    /// P(W_{t_c} >= (difference - 1/2) / (sigma_da / sqrt 2)), with the continuity correction of
    /// eq. 7.10.
    pub p_value: Option<f64>,
}

/// The analysis of one scenario.
#[derive(Debug, Clone)]
pub struct ScenarioReport {
    /// The scenario's name in the results.
    pub name: String,
    /// Its title (the thesis's, for the thesis's scenario keys).
    pub title: String,
    pub pilots: usize,
    /// The conditions compared (t_c of them), in report order; every per-condition vector below
    /// is indexed by position in it.
    pub conditions: Vec<Condition>,
    /// n: how many times each pair of conditions was compared.
    pub n: usize,
    /// The counts by order, for the Bradley-Terry model (indexed like `conditions`).
    pub counts: PairCounts,
    /// pi_ij = alpha_ij / n (eq. 7.2), indexed by position in `conditions` (for the thesis's four,
    /// by [`Condition::index`]).
    pub pair_probabilities: Vec<Vec<f64>>,
    /// a_i (eq. 7.3), indexed like `conditions`.
    pub scores: Vec<f64>,
    pub t1: usize,
    pub t2: usize,
    pub ties: usize,
    /// P1, P2, Po (eq. 7.7).
    pub p1: f64,
    pub p2: f64,
    pub po: f64,
    /// sigma_ai^2 (eq. 7.4) and sigma_da^2 (eq. 7.11).
    pub score_variance: f64,
    pub difference_variance: f64,
    /// D_n (eq. 7.6) and P(chi-square(t_c - 1) >= D_n): the P of H0 of Table 7.2. `None` when the
    /// variance is zero (every verdict a tie, say).
    pub d_n: Option<f64>,
    pub p_h0: Option<f64>,
    pub range_tests: Vec<RangeTest>,
    pub differences: Vec<PairDifference>,
    pub bradley_terry: Analysis,
}

/// The whole report.
#[derive(Debug, Clone)]
pub struct Report {
    pub source: String,
    /// The conditions compared, in report order (the same in every scenario).
    pub conditions: Vec<Condition>,
    pub scenarios: Vec<ScenarioReport>,
}

/// Read a results file and analyse it, over the conditions that appear in it (see [`analyze`]).
pub fn analyze_file(path: &Path) -> Result<Report, Error> {
    let rows = read_results(path)?;
    Ok(analyze(&path.display().to_string(), &rows)?)
}

/// Read a results file and analyse it over the conditions of a plan (`plan.conditions`,
/// `plan.source` naming it): a row with another condition is refused, naming its line.
pub fn analyze_file_for_plan(path: &Path, plan: &super::Plan) -> Result<Report, Error> {
    let rows = read_results(path)?;
    Ok(analyze_conditions(
        &path.display().to_string(),
        &rows,
        &plan.conditions,
        &plan.source,
    )?)
}

/// The conditions results compare when no plan says: those that appear in them, in report order
/// (for the thesis's results, its four).
pub fn conditions_of(rows: &[ResultRow]) -> Vec<Condition> {
    let mut conditions: Vec<Condition> = Vec::new();
    for r in rows {
        for c in [r.first, r.second] {
            if !conditions.contains(&c) {
                conditions.push(c);
            }
        }
    }
    conditions.sort();
    conditions
}

/// Analyse results rows (`source` names them in messages), scenario by scenario: the thesis's
/// scenarios in the thesis's order, then any others in order of appearance. The conditions are
/// those that appear in the rows ([`conditions_of`]); every scenario must compare every pair of
/// them equally often.
pub fn analyze(source: &str, rows: &[ResultRow]) -> Result<Report, InputError> {
    analyze_conditions(source, rows, &conditions_of(rows), "the results")
}

/// [`analyze`] over the given conditions (two or more, in any order; reported in report order).
/// A row comparing a condition outside them is refused naming its line; `origin` names where the
/// conditions came from (a plan file, say) in that message.
pub fn analyze_conditions(source: &str, rows: &[ResultRow], conditions: &[Condition], origin: &str) -> Result<Report, InputError> {
    if rows.is_empty() {
        return Err(InputError::new(source, "no comparisons to analyse"));
    }
    let mut conditions = conditions.to_vec();
    conditions.sort();
    conditions.dedup();
    if conditions.len() < 2 {
        return Err(InputError::new(
            source,
            format!("the analysis needs at least two conditions, {origin} has {}", conditions.len()),
        ));
    }
    for r in rows {
        for (column, c) in [("first", r.first), ("second", r.second)] {
            if !conditions.contains(&c) {
                let index = super::results::COLUMNS.iter().position(|x| *x == column).expect("a column");
                let mut e = InputError::new(
                    source,
                    format!(
                        "{c} is not one of the conditions of {origin} ({})",
                        list_conditions(&conditions, "and")
                    ),
                )
                .field(format!("{column} (column {})", index + 1));
                if r.line > 0 {
                    e = e.at_line(r.line);
                }
                return Err(e);
            }
        }
    }
    let mut names: Vec<&str> = Vec::new();
    for r in rows {
        if !names.contains(&r.scenario.as_str()) {
            names.push(&r.scenario);
        }
    }
    names.sort_by_key(|n| thesis_scenario(n).map(|(k, _)| k).unwrap_or(u32::MAX));
    let scenarios = names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let of: Vec<&ResultRow> = rows.iter().filter(|r| r.scenario == *name).collect();
            analyze_scenario(source, name, &of, &conditions, 2012 + 10 * k as u64)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Report {
        source: source.to_string(),
        conditions,
        scenarios,
    })
}

/// A value that prints as -0.00 prints as 0.00.
fn no_negative_zero(x: f64) -> f64 {
    if x.abs() < 0.005 {
        0.0
    } else {
        x
    }
}

fn round_to_half(x: f64) -> f64 {
    (2.0 * x).round() / 2.0
}

fn analyze_scenario(
    source: &str,
    name: &str,
    rows: &[&ResultRow],
    conditions: &[Condition],
    seed: u64,
) -> Result<ScenarioReport, InputError> {
    let t_c = conditions.len();
    let at = |c: Condition| {
        conditions
            .iter()
            .position(|x| *x == c)
            .expect("rows checked against the conditions")
    };
    let mut counts = PairCounts::new(t_c);
    let mut pilots: Vec<&str> = Vec::new();
    for r in rows {
        counts.add(at(r.first), at(r.second), r.verdict);
        if !pilots.contains(&r.pilot.as_str()) {
            pilots.push(&r.pilot);
        }
    }
    // Butler's analysis needs every pair compared equally often.
    let times = |i: usize, j: usize| (counts.r(i, j) + counts.r(j, i)) as usize;
    let n = times(0, 1);
    for i in 0..t_c {
        for j in i + 1..t_c {
            if times(i, j) != n || n == 0 {
                let all = conditions;
                return Err(InputError::new(
                    source,
                    format!(
                        "the pair {}/{} was compared {} times but {}/{} {n} times: the analysis \
                         needs every pair of {} compared equally often",
                        all[i],
                        all[j],
                        times(i, j),
                        all[0],
                        all[1],
                        list_conditions(conditions, "and")
                    ),
                )
                .field(format!("scenario {name}")));
            }
        }
    }
    let nf = n as f64;
    let t = t_c as f64;

    // Eqs. 7.2-7.3.
    let mut alpha = vec![vec![0.0; t_c]; t_c];
    for r in rows {
        let (i, j) = (at(r.first), at(r.second));
        match r.verdict {
            Verdict::First => alpha[i][j] += 1.0,
            Verdict::Second => alpha[j][i] += 1.0,
            Verdict::Tie => {
                alpha[i][j] += 0.5;
                alpha[j][i] += 0.5;
            }
        }
    }
    let mut pair_probabilities = vec![vec![0.0; t_c]; t_c];
    let mut scores = vec![0.0; t_c];
    for i in 0..t_c {
        for j in 0..t_c {
            pair_probabilities[i][j] = alpha[i][j] / nf;
            scores[i] += alpha[i][j];
        }
    }

    // Eq. 7.7.
    let total = counts.comparisons();
    let (t1, t2, to) = (counts.t1(), counts.t2(), counts.ties());
    let (p1, p2, po) = (t1 / total, t2 / total, to / total);
    let v = p1 * (1.0 - p1) + p2 * (1.0 - p2) - po * (1.0 - po) / 2.0;
    // Eqs. 7.4 and 7.11.
    let score_variance = nf * (t - 1.0) / 2.0 * v;
    let difference_variance = nf * t * v;

    // Eq. 7.6.
    let (d_n, p_h0) = if v > 0.0 {
        let sum_sq: f64 = scores.iter().map(|a| a * a).sum();
        let d = 2.0 * (sum_sq - 0.25 * t * nf * nf * (t - 1.0).powi(2)) / (nf * t * v);
        let chi = ChiSquared::new(t - 1.0).expect("positive DOF");
        (Some(d), Some(chi.sf(d.max(0.0))))
    } else {
        (None, None)
    };

    // Eqs. 7.8-7.12.
    let sigma = difference_variance.sqrt();
    let r_plus = nf * (t - 1.0) - nf / 2.0;
    let mut range_tests = Vec::new();
    if v > 0.0 {
        for level in LEVELS {
            let w = studentized_range::upper_quantile(level, t_c);
            let r_star = round_to_half(w * sigma / std::f64::consts::SQRT_2 + 0.5);
            let critical_range = r_star.min(r_plus);
            let mut differing = Vec::new();
            for i in 0..t_c {
                for j in 0..t_c {
                    if scores[i] > scores[j] && scores[i] - scores[j] >= critical_range {
                        differing.push((conditions[i], conditions[j]));
                    }
                }
            }
            differing.sort_by(|a, b| {
                let d = |p: &(Condition, Condition)| scores[at(p.0)] - scores[at(p.1)];
                d(b).total_cmp(&d(a))
            });
            range_tests.push(RangeTest {
                level,
                w,
                r_star,
                r_plus,
                critical_range,
                differing,
            });
        }
    }
    let mut differences = Vec::new();
    for i in 0..t_c {
        for j in i + 1..t_c {
            let (b, w) = if scores[i] >= scores[j] { (i, j) } else { (j, i) };
            let difference = scores[b] - scores[w];
            let p_value = (v > 0.0).then(|| {
                let q = (difference - 0.5).max(0.0) * std::f64::consts::SQRT_2 / sigma;
                studentized_range::sf(q, t_c)
            });
            differences.push(PairDifference {
                better: conditions[b],
                worse: conditions[w],
                difference,
                p_value,
            });
        }
    }
    differences.sort_by(|a, b| b.difference.total_cmp(&a.difference));

    Ok(ScenarioReport {
        name: name.to_string(),
        title: thesis_scenario(name)
            .map(|(_, t)| t.to_string())
            .unwrap_or_else(|| name.to_string()),
        pilots: pilots.len(),
        conditions: conditions.to_vec(),
        n,
        bradley_terry: bradley_terry::analyse(&counts, seed),
        counts,
        pair_probabilities,
        scores,
        t1: t1 as usize,
        t2: t2 as usize,
        ties: to as usize,
        p1,
        p2,
        po,
        score_variance,
        difference_variance,
        d_n,
        p_h0,
        range_tests,
        differences,
    })
}

impl ScenarioReport {
    /// The position of a condition in [`ScenarioReport::conditions`], if it was compared.
    pub fn position(&self, c: Condition) -> Option<usize> {
        self.conditions.iter().position(|x| *x == c)
    }

    /// The total score of a condition (NaN for a condition not compared).
    pub fn score(&self, c: Condition) -> f64 {
        self.position(c).map(|i| self.scores[i]).unwrap_or(f64::NAN)
    }

    /// The condition the merits are measured from: N when it was compared (Table 7.3's scale),
    /// else the first condition.
    pub fn reference(&self) -> Condition {
        reference_of(&self.conditions)
    }

    /// The merits of a fit of this scenario from [`ScenarioReport::reference`], indexed like
    /// `conditions` (for the thesis's conditions, [`merits_relative_to_n`]).
    pub fn merits(&self, fit: &ModelFit) -> Vec<f64> {
        merits_relative_to(fit, self.position(self.reference()).unwrap_or(0))
    }

    /// The conditions from the best to the worst by Bradley-Terry merit of the reported model
    /// (equal merits in report order); empty when no model could be fitted.
    pub fn ranking(&self) -> Vec<Condition> {
        let Some(fit) = self.bradley_terry.chosen() else {
            return Vec::new();
        };
        let pi = &fit.params().pi;
        let mut order: Vec<usize> = (0..self.conditions.len()).collect();
        order.sort_by(|a, b| pi[*b].total_cmp(&pi[*a]));
        order.into_iter().map(|i| self.conditions[i]).collect()
    }

    /// The range test at `level` (0.05 or 0.10).
    pub fn range_test(&self, level: f64) -> Option<&RangeTest> {
        self.range_tests.iter().find(|r| (r.level - level).abs() < 1e-12)
    }
}

/// N when it is one of `conditions`, else the first.
fn reference_of(conditions: &[Condition]) -> Condition {
    if conditions.contains(&Condition::N) {
        Condition::N
    } else {
        conditions[0]
    }
}

/// Merits on the scale of Table 7.3: pi_i - pi_N, the merits summing to 1, for a fit whose
/// conditions are in report order with N among them (N is then the first: the thesis's four, or
/// any plan that compares N). For other conditions, [`ScenarioReport::merits`].
pub fn merits_relative_to_n(fit: &ModelFit) -> Vec<f64> {
    merits_relative_to(fit, 0)
}

/// pi_i - pi_reference, the merits summing to 1.
pub fn merits_relative_to(fit: &ModelFit, reference: usize) -> Vec<f64> {
    let pi = &fit.params().pi;
    pi.iter().map(|p| p - pi[reference]).collect()
}

// ---------------------------------------------------------------------------------------------
// JSON, in a fixed key order.

/// A JSON value whose objects keep their key order.
#[derive(Debug, Clone)]
enum J {
    Num(f64),
    Int(i64),
    Null,
    Bool(bool),
    Str(String),
    Arr(Vec<J>),
    Obj(Vec<(String, J)>),
}

impl Serialize for J {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            J::Num(x) if x.is_finite() => s.serialize_f64(*x),
            J::Num(_) | J::Null => s.serialize_none(),
            J::Int(i) => s.serialize_i64(*i),
            J::Bool(b) => s.serialize_bool(*b),
            J::Str(t) => s.serialize_str(t),
            J::Arr(items) => {
                let mut seq = s.serialize_seq(Some(items.len()))?;
                for i in items {
                    seq.serialize_element(i)?;
                }
                seq.end()
            }
            J::Obj(entries) => {
                let mut map = s.serialize_map(Some(entries.len()))?;
                for (k, v) in entries {
                    map.serialize_entry(k, v)?;
                }
                map.end()
            }
        }
    }
}

fn opt(x: Option<f64>) -> J {
    x.map(J::Num).unwrap_or(J::Null)
}

fn obj(entries: Vec<(&str, J)>) -> J {
    J::Obj(entries.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
}

fn by_condition(conditions: &[Condition], values: &[f64]) -> J {
    J::Obj(
        conditions
            .iter()
            .zip(values)
            .map(|(c, v)| (c.name().to_string(), J::Num(*v)))
            .collect(),
    )
}

fn level_key(level: f64) -> String {
    format!("{level:.2}")
}

fn model_json(s: &ScenarioReport, fit: &ModelFit, p_order: Option<f64>) -> Vec<(&'static str, J)> {
    let p = fit.params();
    let est = &fit.estimate;
    let conditions = &s.conditions;
    vec![
        ("model", J::Str(fit.model.name().to_string())),
        ("merits", by_condition(conditions, &s.merits(fit))),
        ("gamma", J::Num(p.gamma)),
        ("nu", J::Num(p.nu)),
        ("p_order", opt(p_order)),
        ("p_equal", opt(fit.p_equal)),
        ("gof", opt(fit.quality.p_value)),
        ("R", opt(fit.quality.correlation)),
        ("pi", by_condition(conditions, &p.pi)),
        ("log_likelihood", J::Num(est.fit.log_likelihood)),
        ("gof_statistic", J::Num(fit.quality.statistic)),
        ("gof_dof", J::Num(fit.quality.dof)),
        ("converged", J::Bool(est.fit.converged)),
        ("iterations", J::Int(est.fit.iterations as i64)),
        ("random_starts", J::Int(est.random_starts as i64)),
        ("unique", J::Bool(est.starts_agree)),
    ]
}

fn scenario_json(s: &ScenarioReport) -> J {
    let pairs = J::Obj(
        s.conditions
            .iter()
            .enumerate()
            .map(|(i, a)| {
                (
                    a.name().to_string(),
                    J::Obj(
                        s.conditions
                            .iter()
                            .enumerate()
                            .filter(|(_, b)| *b != a)
                            .map(|(j, b)| (b.name().to_string(), J::Num(s.pair_probabilities[i][j])))
                            .collect(),
                    ),
                )
            })
            .collect(),
    );
    let critical = J::Obj(
        s.range_tests
            .iter()
            .map(|r| (level_key(r.level), J::Num(r.critical_range)))
            .collect(),
    );
    let range = J::Obj(
        s.range_tests
            .iter()
            .map(|r| {
                (
                    level_key(r.level),
                    obj(vec![
                        ("W", J::Num(r.w)),
                        ("R_star", J::Num(r.r_star)),
                        ("R_plus", J::Num(r.r_plus)),
                        ("R", J::Num(r.critical_range)),
                        (
                            "differing",
                            J::Arr(
                                r.differing
                                    .iter()
                                    .map(|(a, b)| J::Arr(vec![J::Str(a.name().into()), J::Str(b.name().into())]))
                                    .collect(),
                            ),
                        ),
                    ]),
                )
            })
            .collect(),
    );
    let differences = J::Arr(
        s.differences
            .iter()
            .map(|d| {
                obj(vec![
                    ("better", J::Str(d.better.name().into())),
                    ("worse", J::Str(d.worse.name().into())),
                    ("difference", J::Num(d.difference)),
                    ("p", opt(d.p_value)),
                ])
            })
            .collect(),
    );
    let bt = &s.bradley_terry;
    let mut bt_entries: Vec<(&str, J)> = match bt.chosen() {
        Some(fit) => model_json(s, fit, bt.p_order),
        None => vec![("model", J::Null)],
    };
    bt_entries.push(("uniqueness_condition", J::Bool(bt.uniqueness_condition)));
    for (key, fit) in [("without_order", &bt.without_order), ("with_order", &bt.with_order)] {
        bt_entries.push((key, fit.as_ref().map(|f| obj(model_json(s, f, bt.p_order))).unwrap_or(J::Null)));
    }
    obj(vec![
        ("title", J::Str(s.title.clone())),
        ("pilots", J::Int(s.pilots as i64)),
        ("n", J::Int(s.n as i64)),
        ("comparisons", J::Int((s.t1 + s.t2 + s.ties) as i64)),
        ("scores", by_condition(&s.conditions, &s.scores)),
        ("pair_probabilities", pairs),
        ("T1", J::Int(s.t1 as i64)),
        ("T2", J::Int(s.t2 as i64)),
        ("To", J::Int(s.ties as i64)),
        ("P1", J::Num(s.p1)),
        ("P2", J::Num(s.p2)),
        ("Po", J::Num(s.po)),
        ("D_n", opt(s.d_n)),
        ("p_H0", opt(s.p_h0)),
        ("critical_range", critical),
        ("range_test", range),
        ("differences", differences),
        ("bradley_terry", obj(bt_entries)),
    ])
}

impl Report {
    /// The JSON rendering:
    /// `{"scenarios": {NAME: {"scores": {COND: x}, "P1": x, "P2": x, "Po": x, "p_H0": x,
    /// "critical_range": {"0.05": x, "0.10": x}, "bradley_terry": {"merits": {COND: x},
    /// "gamma": x, "nu": x, "p_order": x, "p_equal": x, "gof": x, "R": x, ...}, ...}}}`.
    /// A value that cannot be computed is `null`.
    pub fn to_json(&self) -> String {
        let j = obj(vec![(
            "scenarios",
            J::Obj(self.scenarios.iter().map(|s| (s.name.clone(), scenario_json(s))).collect()),
        )]);
        serde_json::to_string_pretty(&j).expect("JSON of plain values")
    }

    /// The text rendering: Tables 7.1, 7.2 and 7.3 with the range test.
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        let f2 = |x: Option<f64>| x.map(|v| format!("{v:.2}")).unwrap_or_else(|| "-".into());
        let stars = |p: Option<f64>| match p {
            Some(p) if p < 0.05 => "**",
            Some(p) if p < 0.10 => "* ",
            _ => "  ",
        };
        let width = self.scenarios.iter().map(|s| s.title.len()).max().unwrap_or(8).max(8);
        // One column a condition: " {:>6}" each, joined, as the thesis's four were printed.
        let columns = |cells: Vec<String>| cells.iter().map(|c| format!("{c:>6}")).collect::<Vec<_>>().join(" ");
        let heads = columns(self.conditions.iter().map(|c| c.name().to_string()).collect());

        out.push_str(&format!("Paired comparisons of {} (Ko 2012, Section 7.2.1)\n\n", self.source));
        out.push_str("Total scores (eqs. 7.2-7.3, Table 7.1)\n");
        out.push_str(&format!("{:width$}  pilots   n  {heads}\n", "Scenario"));
        for s in &self.scenarios {
            let scores = columns(s.scores.iter().map(|x| format!("{x:.1}")).collect());
            out.push_str(&format!("{:width$}  {:>6} {:>3}  {scores}\n", s.title, s.pilots, s.n));
        }

        out.push_str(
            "\nOverall test of significance (eqs. 7.4-7.7, Table 7.2) and range test \
             (eqs. 7.8-7.12)\n",
        );
        out.push_str(&format!(
            "{:width$}    P1    P2    Po     D_n  P of H0    R 5%  R 10%  differing (range test)\n",
            "Scenario"
        ));
        for s in &self.scenarios {
            let r = |l: f64| {
                s.range_test(l)
                    .map(|r| format!("{:.1}", r.critical_range))
                    .unwrap_or_else(|| "-".into())
            };
            let mut differing: Vec<String> = Vec::new();
            for (k, level) in LEVELS.iter().enumerate() {
                if let Some(rt) = s.range_test(*level) {
                    for (a, b) in &rt.differing {
                        let earlier = k > 0 && s.range_test(LEVELS[k - 1]).is_some_and(|e| e.differing.contains(&(*a, *b)));
                        if !earlier {
                            let p = s
                                .differences
                                .iter()
                                .find(|d| d.better == *a && d.worse == *b)
                                .and_then(|d| d.p_value);
                            differing.push(format!("{a} > {b} at {:.0}% (P = {})", level * 100.0, f2(p)));
                        }
                    }
                }
            }
            let differing = if differing.is_empty() {
                "none".to_string()
            } else {
                differing.join(", ")
            };
            out.push_str(&format!(
                "{:width$}  {:>4.2}  {:>4.2}  {:>4.2}  {:>6}  {:>5}{}  {:>6} {:>6}  {}\n",
                s.title,
                s.p1,
                s.p2,
                s.po,
                f2(s.d_n),
                f2(s.p_h0),
                stars(s.p_h0),
                r(0.05),
                r(0.10),
                differing
            ));
        }

        out.push_str("\nExtended Bradley-Terry model fits (eqs. 7.13-7.19, Appendix C.2, Table 7.3)\n");
        out.push_str(&format!(
            "{:width$}   model        G.O.F.     R  P(gamma=1)  P(equal)  {heads}  gamma     nu\n",
            "Scenario"
        ));
        let mut notes: Vec<String> = Vec::new();
        for s in &self.scenarios {
            let bt = &s.bradley_terry;
            let chosen = bt.chosen().map(|c| c.model);
            let mut first = true;
            for fit in [&bt.without_order, &bt.with_order].into_iter().flatten() {
                let m = columns(s.merits(fit).into_iter().map(|x| format!("{:.2}", no_negative_zero(x))).collect());
                let p = fit.params();
                let mark = if Some(fit.model) == chosen { '*' } else { ' ' };
                let label = match fit.model {
                    bradley_terry::Model::Ties => "ties",
                    bradley_terry::Model::TiesAndOrder => "ties+order",
                };
                out.push_str(&format!(
                    "{:width$} {mark} {:<11} {:>6}  {:>5}  {:>8}    {:>5}{}  {m}  {:>5.2}  {:>5.2}\n",
                    if first { s.title.as_str() } else { "" },
                    label,
                    f2(fit.quality.p_value),
                    f2(fit.quality.correlation),
                    if first { f2(bt.p_order) } else { String::new() },
                    f2(fit.p_equal),
                    stars(fit.p_equal),
                    p.gamma,
                    p.nu
                ));
                first = false;
                if !fit.estimate.fit.converged {
                    notes.push(format!(
                        "{} ({label}): the iteration did not converge in {} iterations",
                        s.title, fit.estimate.fit.iterations
                    ));
                } else if !fit.estimate.starts_agree {
                    notes.push(format!(
                        "{} ({label}): the {} random starts did not all reach the same estimate \
                         (merits differ by up to {:.2e}): the estimate is not unique",
                        s.title, fit.estimate.random_starts, fit.estimate.spread
                    ));
                }
            }
            if bt.with_order.is_none() {
                notes.push(format!(
                    "{}: the model with order effect cannot be estimated (no preference for the \
                     condition presented first)",
                    s.title
                ));
            }
        }
        let reference = reference_of(&self.conditions);
        let scale = if reference == Condition::N {
            "the scale of Table 7.3".to_string()
        } else {
            format!("no N was compared, so the merits are from {reference}")
        };
        out.push_str(&format!(
            "Merits are pi_i - pi_{reference} with the merits summing to 1 ({scale}). \
             * marks the model the thesis's rule reports:\nwith order effect when P(gamma=1) < \
             0.10 or the fit without it has G.O.F. < 0.10. Every fit was repeated from {} random \
             starts;\n",
            bradley_terry::RANDOM_STARTS
        ));
        if notes.is_empty() {
            out.push_str("all starts reached the same estimate.\n");
        } else {
            out.push_str("except:\n");
            for n in notes {
                out.push_str(&format!("  {n}\n"));
            }
        }
        out.push_str("** significant at the 5% level, * at the 10% level.\n");
        out
    }
}

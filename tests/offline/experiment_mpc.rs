//! Plans that compare the MPC: the shipped `config/experiments/mpc.toml` is a balanced design, and
//! the analysis over three and five conditions ranks them as constructed verdicts say it must.

use std::collections::BTreeMap;
use std::path::PathBuf;

use hexcue::commands::experiment::analysis::{analyze_conditions, conditions_of};
use hexcue::commands::experiment::bradley_terry::Model;
use hexcue::commands::experiment::plan::Plan;
use hexcue::commands::experiment::results::parse_results;
use hexcue::commands::experiment::{analyze, plot_scores, Condition, Report, ResultRow, Verdict};

use Condition::{Mpc, Omega, C, F, N};

fn mpc_plan() -> Plan {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/experiments/mpc.toml");
    Plan::load(&path).expect("the shipped MPC plan loads")
}

#[test]
fn the_shipped_mpc_plan_is_balanced() {
    let plan = mpc_plan();
    assert_eq!(plan.conditions, [N, C, Mpc]);
    assert_eq!(plan.pilots.len(), 4);
    let keys: Vec<(&str, u32)> = plan.scenarios.iter().map(|s| (s.key.as_str(), s.number)).collect();
    let thesis: Vec<(&str, u32)> = hexcue::commands::experiment::THESIS_SCENARIOS
        .iter()
        .map(|(k, n, _)| (*k, *n))
        .collect();
    assert_eq!(keys, thesis, "the thesis's six scenarios");
    // Per scenario: each ordered pair, over the pilots.
    let mut orders: BTreeMap<(&str, Condition, Condition), usize> = BTreeMap::new();
    for pilot in &plan.pilots {
        assert_eq!(pilot.blocks.len(), 6);
        assert_eq!(pilot.sequence().len(), 18, "pilot {}", pilot.id);
        for block in &pilot.blocks {
            // Every pair of the plan's conditions once.
            assert_eq!(block.pairs.len(), 3);
            for (i, a) in plan.conditions.iter().enumerate() {
                for b in &plan.conditions[i + 1..] {
                    let flown = block
                        .pairs
                        .iter()
                        .filter(|p| (p.first, p.second) == (*a, *b) || (p.first, p.second) == (*b, *a))
                        .count();
                    assert_eq!(flown, 1, "pilot {} {}: {a}/{b}", pilot.id, block.scenario);
                }
            }
            // Each condition first once and second once; never twice in a row.
            for c in &plan.conditions {
                assert_eq!(block.pairs.iter().filter(|p| p.first == *c).count(), 1);
            }
            let runs: Vec<Condition> = block.pairs.iter().flat_map(|p| [p.first, p.second]).collect();
            assert!(
                runs.windows(2).all(|w| w[0] != w[1]),
                "pilot {} {}: {runs:?}",
                pilot.id,
                block.scenario
            );
            for p in &block.pairs {
                *orders.entry((block.scenario.as_str(), p.first, p.second)).or_default() += 1;
            }
        }
    }
    // Both orders of every pair twice in every scenario.
    assert_eq!(orders.len(), 6 * 6);
    assert!(orders.values().all(|&n| n == 2), "{orders:?}");
    // Each pilot's scenario order is different in every position.
    for k in 0..6 {
        let at: Vec<&str> = plan.pilots.iter().map(|p| p.blocks[k].scenario.as_str()).collect();
        let mut unique = at.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), 4, "position {k}: {at:?}");
    }
}

/// One row a comparison of `plan`: the condition earlier in `best_first` is preferred, except that
/// the first pilot's verdicts are all ties (ties keep the Bradley-Terry estimate finite: with a
/// condition never beaten and never tied, its merit has no maximum).
fn constructed(plan: &Plan, best_first: &[Condition]) -> Vec<ResultRow> {
    let rank = |c: Condition| best_first.iter().position(|x| *x == c).unwrap();
    let mut rows = Vec::new();
    for (k, pilot) in plan.pilots.iter().enumerate() {
        for block in &pilot.blocks {
            for p in &block.pairs {
                let verdict = if k == 0 {
                    Verdict::Tie
                } else if rank(p.first) < rank(p.second) {
                    Verdict::First
                } else {
                    Verdict::Second
                };
                rows.push(ResultRow {
                    line: 0,
                    pilot: pilot.id.clone(),
                    scenario: block.scenario.clone(),
                    first: p.first,
                    second: p.second,
                    verdict,
                    timestamp: None,
                });
            }
        }
    }
    rows
}

/// The conditions from the best, by the merits of both Bradley-Terry fits, which must agree.
fn assert_ranked(report: &Report, best_first: &[Condition]) {
    for s in &report.scenarios {
        assert_eq!(s.ranking(), best_first, "{}", s.name);
        for fit in [&s.bradley_terry.without_order, &s.bradley_terry.with_order].into_iter().flatten() {
            assert!(fit.estimate.fit.converged, "{} {:?}", s.name, fit.model);
            let pi = &fit.params().pi;
            for w in best_first.windows(2) {
                let (better, worse) = (s.position(w[0]).unwrap(), s.position(w[1]).unwrap());
                assert!(
                    pi[better] > pi[worse],
                    "{} {:?}: {} {} <= {} {}",
                    s.name,
                    fit.model,
                    w[0],
                    pi[better],
                    w[1],
                    pi[worse]
                );
            }
            let merits = s.merits(fit);
            assert_eq!(merits[s.position(s.reference()).unwrap()], 0.0);
        }
    }
}

#[test]
fn three_conditions_the_mpc_always_preferred_ranks_first() {
    let plan = mpc_plan();
    let best = [Mpc, C, N];
    let rows = constructed(&plan, &best);
    let report = analyze("constructed.csv", &rows).unwrap();
    assert_eq!(report.conditions, [N, C, Mpc]);
    assert_ranked(&report, &best);
    for s in &report.scenarios {
        // n = 4 per pair: the better wins 3 and ties 1 (pilot 1). Scores N, C, MPC (eq. 7.3).
        assert_eq!((s.n, s.pilots), (4, 4));
        assert_eq!(s.scores, [1.0, 4.0, 7.0], "{}", s.name);
        assert_eq!(s.score(Mpc), 7.0);
        assert!(s.score(F).is_nan(), "F is not compared");
        assert_eq!((s.t1 + s.t2, s.ties), (9, 3));
        // R+ = n (t_c - 1) - n/2 = 6; W for three means (published tables: 3.314, 2.902).
        let r5 = s.range_test(0.05).unwrap();
        let r10 = s.range_test(0.10).unwrap();
        assert!((r5.w - 3.314).abs() < 1e-3 && (r10.w - 2.902).abs() < 1e-3, "{} {}", r5.w, r10.w);
        assert_eq!(r5.r_plus, 6.0);
        // The MPC against N differs by 6 = R+: at least that pair differs, the best first.
        assert!(r5.critical_range <= 6.0);
        assert_eq!(r5.differing.first(), Some(&(Mpc, N)), "{}", s.name);
        assert_eq!(s.differences[0].better, Mpc);
        assert_eq!(s.differences[0].worse, N);
        assert_eq!(s.differences[0].difference, 6.0);
        // Chi-square with t_c - 1 = 2 DOF (eq. 7.6): D_n well beyond its 5 % point.
        assert!(s.p_h0.unwrap() < 0.05, "{}", s.name);
        let fit = s.bradley_terry.without_order.as_ref().unwrap();
        assert_eq!(fit.model, Model::Ties);
        // G.O.F. without order effect: t_c (t_c - 2) = 3 DOF for the full design.
        assert_eq!(fit.quality.dof, 3.0);
        assert!(fit.p_equal.unwrap() < 0.05);
    }
    // The same over the plan's conditions, and in the text, JSON and chart.
    let planned = analyze_conditions("constructed.csv", &rows, &plan.conditions, &plan.source).unwrap();
    assert_eq!(planned.to_json(), report.to_json());
    let text = report.to_text();
    assert!(text.contains("     N      C    MPC"), "{text}");
    assert!(text.contains("MPC > N at 5%"), "{text}");
    assert!(text.contains("Merits are pi_i - pi_N"), "{text}");
    let json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    let roll = &json["scenarios"]["large-roll"];
    assert_eq!(roll["scores"]["MPC"], 7.0);
    assert_eq!(roll["scores"].as_object().unwrap().len(), 3);
    assert_eq!(roll["bradley_terry"]["merits"]["N"], 0.0);
    assert!(roll["bradley_terry"]["merits"]["MPC"].as_f64().unwrap() > roll["bradley_terry"]["merits"]["C"].as_f64().unwrap());
    assert_eq!(roll["pair_probabilities"]["MPC"]["N"], 0.875);
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("scores.png");
    plot_scores(&report, &png).unwrap();
    assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
}

/// All five conditions, each pair once per pilot, the second pilot in the reverse orders.
const FIVE: &str = r#"
conditions = ["N", "F", "Omega", "C", "MPC"]

[scenarios.large-roll]
number = 3
title = "Large Roll"

[pilots.1]
large-roll = "N/F, Omega/C, MPC/N, F/Omega, C/MPC, N/Omega, F/C, Omega/MPC, C/N, MPC/F"

[pilots.2]
large-roll = "F/N, C/Omega, N/MPC, Omega/F, MPC/C, Omega/N, C/F, MPC/Omega, N/C, F/MPC"

[pilots.3]
large-roll = "MPC/F, C/N, Omega/MPC, F/C, N/Omega, C/MPC, F/Omega, MPC/N, Omega/C, N/F"
"#;

#[test]
fn five_conditions_rank_as_constructed() {
    let plan = Plan::parse("five.toml", FIVE).unwrap();
    assert_eq!(plan.conditions, Condition::EVERY);
    // The MPC best, then C, Omega, F, N.
    let best = [Mpc, C, Omega, F, N];
    let rows = constructed(&plan, &best);
    let report = analyze("constructed.csv", &rows).unwrap();
    assert_eq!(report.conditions, Condition::EVERY);
    assert_ranked(&report, &best);
    let s = &report.scenarios[0];
    // n = 3: the better wins twice and ties once: a_i = 2 (rank below) + 0.5 * 4.
    assert_eq!(s.n, 3);
    assert_eq!(s.scores, [2.0, 4.0, 6.0, 8.0, 10.0]);
    // W for five means (published tables: 3.858 at 5 %, 3.478 at 10 %); R+ = 3 * 4 - 1.5.
    let r5 = s.range_test(0.05).unwrap();
    assert!((r5.w - 3.858).abs() < 1e-3, "{}", r5.w);
    assert!((s.range_test(0.10).unwrap().w - 3.478).abs() < 1e-3);
    assert_eq!(r5.r_plus, 10.5);
    assert_eq!(s.differences.len(), 10);
    assert_eq!((s.differences[0].better, s.differences[0].worse), (Mpc, N));
    let text = report.to_text();
    assert!(text.contains("     N      F  Omega      C    MPC"), "{text}");
    // The results file round trip: MPC as written.
    let csv = hexcue::commands::experiment::results::to_csv(&rows, true);
    let again = parse_results("again.csv", &csv).unwrap();
    assert_eq!(conditions_of(&again), Condition::EVERY);
    assert_eq!(analyze("again.csv", &again).unwrap().scenarios[0].scores, s.scores);

    // Without N the merits are from the first condition, and the report says so.
    let without_n: Vec<ResultRow> = rows.iter().filter(|r| r.first != N && r.second != N).cloned().collect();
    let report = analyze("constructed.csv", &without_n).unwrap();
    assert_eq!(report.conditions, [F, Omega, C, Mpc]);
    assert_eq!(report.scenarios[0].reference(), F);
    assert_ranked(&report, &[Mpc, C, Omega, F]);
    assert!(report.to_text().contains("pi_i - pi_F"), "{}", report.to_text());
}

#[test]
fn results_outside_the_plans_conditions_are_refused_naming_the_line() {
    let plan = mpc_plan();
    let text = "pilot,scenario,first,second,verdict\n1,large-roll,C,MPC,first\n1,large-roll,F,C,tie\n";
    let rows = parse_results("r.csv", text).unwrap();
    let e = analyze_conditions("r.csv", &rows, &plan.conditions, "mpc.toml").unwrap_err();
    assert_eq!(
        e.to_string(),
        "r.csv:3: first (column 3): F is not one of the conditions of mpc.toml (N, C and MPC)"
    );
    // Inferred from the rows, a pair never compared is refused.
    let e = analyze("r.csv", &rows).unwrap_err();
    assert!(e.message.contains("needs every pair of F, C and MPC compared equally often"), "{e}");
}

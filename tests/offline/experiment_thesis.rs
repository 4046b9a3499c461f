//! The analysis reproduces Section 7.2.1 of the thesis.
//!
//! The thesis does not print the verdicts (the underlines of Tables C.1-C.5 that marked them are
//! lost in its text), so the results here are constructed: for each scenario, 30 verdicts on the
//! pairs and orders of Tables C.1-C.5 (the shipped `config/experiments/thesis.toml`) chosen so
//! that the total scores are those of Table 7.1 and T1, T2, To those of Table 7.2 (P1, P2, Po
//! times 30). The non-parametric analysis depends on nothing else, and neither does the
//! Bradley-Terry fit (its sufficient statistics are the scores, T2, To and the orders of the
//! design), so Table 7.2 and the merits, gamma, nu, P(gamma = 1) and P(equal) of Table 7.3 must
//! come out as printed. G.O.F. and R depend on the verdicts pair by pair and are not compared.
//! The constructed file is shipped as `config/experiments/thesis-constructed-results.csv`.

use std::path::PathBuf;

use hexcue::commands::experiment::analysis::{merits_relative_to_n, ScenarioReport};
use hexcue::commands::experiment::bradley_terry::Model;
use hexcue::commands::experiment::plan::Plan;
use hexcue::commands::experiment::{analyze_file, plot_scores, Condition, Report};

use Condition::{Omega, F, N};

fn thesis_plan() -> Plan {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/experiments/thesis.toml");
    Plan::load(&path).expect("the shipped plan loads")
}

/// Per scenario: the verdicts of pilots 1 to 5, each pilot's six pairs in flight order
/// (1 = first preferred, 2 = second preferred, t = tie).
const VERDICTS: [(&str, &str); 6] = [
    ("severe-stall", "tt2t2212t2212212t111212t21t2tt"),
    ("modest-stall", "222t22t22tt1tt1121t221122t1t1t"),
    ("large-roll", "1t2t211222ttt222112t122121112t"),
    ("rudder-hard-over", "112112t221t1122ttttttt12t2t2t1"),
    ("windshear", "ttt2tt22222ttt2t1tttt121t2211t"),
    ("pilot-induced-stall", "tt1tt1tt21121t2212212222t21t2t"),
];

/// Table 7.1 (scores N, F, Omega, C) and Table 7.2 (P1, P2, Po, P of H0).
const TABLE_7_1_7_2: [(&str, [f64; 4], [f64; 4]); 6] = [
    ("severe-stall", [8.5, 9.0, 5.5, 7.0], [0.27, 0.43, 0.30, 0.53]),
    ("modest-stall", [3.5, 10.0, 7.5, 9.0], [0.27, 0.40, 0.33, 0.06]),
    ("large-roll", [6.0, 11.5, 3.0, 9.5], [0.33, 0.43, 0.23, 0.01]),
    ("rudder-hard-over", [3.5, 8.0, 10.5, 8.0], [0.30, 0.30, 0.40, 0.04]),
    ("windshear", [6.5, 10.0, 8.0, 5.5], [0.17, 0.33, 0.50, 0.18]),
    ("pilot-induced-stall", [7.5, 6.0, 7.5, 9.0], [0.27, 0.40, 0.33, 0.71]),
];

/// Table 7.3, model with ties and no order effect: merits (N, F, Omega, C), nu, P(gamma = 1),
/// P(equal merits).
const TABLE_7_3_TIES: [(&str, [f64; 4], f64, f64, f64); 6] = [
    ("severe-stall", [0.0, 0.05, -0.19, -0.11], 0.90, 0.32, 0.53),
    ("modest-stall", [0.0, 0.42, 0.14, 0.28], 1.27, 0.29, 0.04),
    ("large-roll", [0.0, 0.51, -0.06, 0.20], 0.86, 0.16, 0.01),
    ("rudder-hard-over", [0.0, 0.17, 0.55, 0.17], 1.84, 0.77, 0.02),
    ("windshear", [0.0, 0.46, 0.11, -0.04], 2.40, 0.07, 0.18),
    ("pilot-induced-stall", [0.0, -0.09, 0.00, 0.14], 1.04, 0.20, 0.71),
];

/// Table 7.3, model with ties and order effect: merits, gamma, nu, P(equal merits).
const TABLE_7_3_ORDER: [(&str, [f64; 4], f64, f64, f64); 2] = [
    ("large-roll", [0.0, 0.57, -0.04, 0.21], 2.22, 1.38, 0.00),
    ("windshear", [0.0, 0.59, 0.13, -0.02], 3.12, 4.89, 0.09),
];

/// Printed to two decimals: the computed value must round to it (half a unit of the last
/// digit, with room for a value that sits on the boundary).
fn assert_2dp(what: &str, computed: f64, printed: f64) {
    assert!(
        (computed - printed).abs() <= 0.0051,
        "{what}: computed {computed:.4}, the thesis prints {printed:.2}"
    );
}

fn results_csv(plan: &Plan) -> String {
    let mut text = String::from("pilot,scenario,first,second,verdict,timestamp\n");
    for (scenario, verdicts) in VERDICTS {
        let mut v = verdicts.chars();
        for pilot in &plan.pilots {
            let block = pilot.blocks.iter().find(|b| b.scenario == scenario).unwrap();
            for pair in &block.pairs {
                let verdict = match v.next().unwrap() {
                    '1' => "first",
                    '2' => "second",
                    _ => "tie",
                };
                text.push_str(&format!("{},{scenario},{},{},{verdict},\n", pilot.id, pair.first, pair.second));
            }
        }
        assert!(v.next().is_none());
    }
    text
}

/// The constructed results, shipped for trying `experiment analyze`.
fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/experiments/thesis-constructed-results.csv")
}

fn report() -> Report {
    analyze_file(&shipped()).expect("the constructed results analyse")
}

#[test]
fn the_shipped_results_are_the_constructed_ones() {
    let text = std::fs::read_to_string(shipped()).unwrap();
    assert_eq!(text, results_csv(&thesis_plan()));
}

fn scenario<'a>(r: &'a Report, name: &str) -> &'a ScenarioReport {
    r.scenarios.iter().find(|s| s.name == name).unwrap()
}

#[test]
fn table_7_1_and_7_2_come_out() {
    let r = report();
    let names: Vec<&str> = r.scenarios.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, VERDICTS.map(|v| v.0), "the thesis's order");
    for (name, scores, [p1, p2, po, p_h0]) in TABLE_7_1_7_2 {
        let s = scenario(&r, name);
        assert_eq!((s.pilots, s.n, s.t1 + s.t2 + s.ties), (5, 5, 30), "{name}");
        assert_eq!(s.scores, scores, "{name}: Table 7.1");
        assert_2dp(&format!("{name} P1"), s.p1, p1);
        assert_2dp(&format!("{name} P2"), s.p2, p2);
        assert_2dp(&format!("{name} Po"), s.po, po);
        assert_2dp(&format!("{name} P of H0"), s.p_h0.unwrap(), p_h0);
    }
    // design/mda.md: Severe Stall D = 2.22 (2.2314), p = 0.53.
    let severe = scenario(&r, "severe-stall");
    assert!((severe.d_n.unwrap() - 2.2314).abs() < 1e-3);
}

#[test]
fn the_critical_ranges_and_the_differing_pairs_come_out() {
    let r = report();
    let range = |name: &str, level: f64| scenario(&r, name).range_test(level).unwrap().clone();
    // Section 7.2.1.1: R- = 7.5 (Large Roll, 5 %), 7.0 (Rudder Hard-over, 5 %), 6.5 (Modest
    // Stall, 10 %), and the pairs found different.
    let roll = range("large-roll", 0.05);
    assert_eq!(roll.critical_range, 7.5);
    assert!((roll.w - 3.633).abs() < 5e-4);
    assert_eq!(roll.differing, [(F, Omega)]);
    let rudder = range("rudder-hard-over", 0.05);
    assert_eq!(rudder.critical_range, 7.0);
    assert_eq!(rudder.differing, [(Omega, N)]);
    let modest = range("modest-stall", 0.10);
    assert_eq!(modest.critical_range, 6.5);
    assert!((modest.w - 3.240).abs() < 5e-4);
    assert_eq!(modest.differing, [(F, N)]);
    assert!(range("modest-stall", 0.05).differing.is_empty());
    for name in ["severe-stall", "windshear", "pilot-induced-stall"] {
        assert!(range(name, 0.10).differing.is_empty(), "{name}");
    }
    // R+ = n (t_c - 1) - n / 2 = 12.5 never binds here.
    assert_eq!(roll.r_plus, 12.5);
}

#[test]
fn table_7_3_merits_gamma_nu_and_tests_come_out() {
    let r = report();
    for (name, merits, nu, p_order, p_equal) in TABLE_7_3_TIES {
        let bt = &scenario(&r, name).bradley_terry;
        let fit = bt.without_order.as_ref().unwrap();
        assert_eq!(fit.model, Model::Ties);
        assert!(fit.estimate.fit.converged && fit.estimate.starts_agree, "{name}");
        let m = merits_relative_to_n(fit);
        for c in Condition::THESIS {
            assert_2dp(&format!("{name} merit {c}"), m[c.index()], merits[c.index()]);
        }
        assert_eq!(fit.params().gamma, 1.0);
        assert_2dp(&format!("{name} nu"), fit.params().nu, nu);
        assert_2dp(&format!("{name} P(gamma = 1)"), bt.p_order.unwrap(), p_order);
        assert_2dp(&format!("{name} P(equal)"), fit.p_equal.unwrap(), p_equal);
        assert!((fit.params().pi.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    for (name, merits, gamma, nu, p_equal) in TABLE_7_3_ORDER {
        let bt = &scenario(&r, name).bradley_terry;
        let fit = bt.with_order.as_ref().unwrap();
        assert!(fit.estimate.fit.converged && fit.estimate.starts_agree, "{name}");
        let m = merits_relative_to_n(fit);
        for c in Condition::THESIS {
            assert_2dp(&format!("{name} merit {c}"), m[c.index()], merits[c.index()]);
        }
        assert_2dp(&format!("{name} gamma"), fit.params().gamma, gamma);
        assert_2dp(&format!("{name} nu"), fit.params().nu, nu);
        assert_2dp(&format!("{name} P(equal)"), fit.p_equal.unwrap(), p_equal);
    }
    // As in the thesis, the order effect is reported for the Windshear (P(gamma = 1) < 0.10);
    // the others are reported without it unless their fit without it is poor.
    let wind = &scenario(&r, "windshear").bradley_terry;
    assert_eq!(wind.chosen().unwrap().model, Model::TiesAndOrder);
    for name in ["severe-stall", "modest-stall", "rudder-hard-over", "pilot-induced-stall"] {
        let bt = &scenario(&r, name).bradley_terry;
        let poor = bt.without_order.as_ref().unwrap().quality.p_value.unwrap() < 0.10;
        let expected = if poor { Model::TiesAndOrder } else { Model::Ties };
        assert_eq!(bt.chosen().unwrap().model, expected, "{name}");
    }
}

#[test]
fn renders_text_and_json() {
    let r = report();
    let text = r.to_text();
    if std::env::var_os("HEXCUE_SHOW_REPORT").is_some() {
        eprintln!("{text}");
    }
    for needle in ["Large Roll", "Rudder Hard-over", "F > Omega at 5%", "Omega > N at 5%"] {
        assert!(text.contains(needle), "{needle} missing from\n{text}");
    }
    assert!(text.contains("F > N at 10%"), "{text}");
    let json_text = r.to_json();
    if std::env::var_os("HEXCUE_SHOW_REPORT").is_some() {
        eprintln!("{json_text}");
    }
    let json: serde_json::Value = serde_json::from_str(&json_text).unwrap();
    assert_eq!(json.as_object().unwrap().len(), 1, "only \"scenarios\" at the top");
    let roll = &json["scenarios"]["large-roll"];
    assert_eq!(roll["scores"]["F"], 11.5);
    assert_eq!(roll["scores"]["Omega"], 3.0);
    assert_eq!(roll["critical_range"]["0.05"], 7.5);
    assert!(roll["critical_range"]["0.10"].is_number());
    for key in ["P1", "P2", "Po", "p_H0"] {
        assert!(roll[key].is_number(), "{key}");
    }
    let bt = &roll["bradley_terry"];
    for key in ["gamma", "nu", "p_order", "p_equal", "gof", "R"] {
        assert!(bt[key].is_number(), "{key}: {bt}");
    }
    assert_eq!(bt["merits"]["N"], 0.0);
    assert!(bt["merits"]["C"].is_number());
    assert_eq!(json["scenarios"].as_object().unwrap().len(), 6);
}

#[test]
fn draws_the_score_chart() {
    let r = report();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scores.png");
    plot_scores(&r, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    if let Ok(keep) = std::env::var("HEXCUE_KEEP_PLOT") {
        std::fs::copy(&path, keep).unwrap();
    }
}

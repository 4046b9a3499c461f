//! The paired-comparison experiment's files, both parsers on every input:
//!
//! - `Plan::parse` (TOML) never panics; an accepted plan has unique scenario numbers in 1..=999,
//!   two or more conditions in report order, every pilot flies every scenario once, every block
//!   compares every pair of the plan's conditions equally often and in balanced order, and `sequence` lists every pair of every block.
//! - `parse_results` (CSV) never panics; accepted rows have non-empty pilot and scenario, two
//!   different conditions, and survive a round trip through `to_csv` (with and without header).

#![no_main]

use hexcue::commands::experiment::plan::Plan;
use hexcue::commands::experiment::results::{parse_results, to_csv, ResultRow, COLUMNS};
use hexcue::commands::experiment::Condition;
use hexcue_fuzz::check_error;
use libfuzzer_sys::fuzz_target;

fn check_plan(plan: &Plan) {
    assert!(!plan.scenarios.is_empty() && !plan.pilots.is_empty());
    for (i, s) in plan.scenarios.iter().enumerate() {
        assert!((1..=999).contains(&s.number));
        assert!(plan.scenarios[..i].iter().all(|o| o.number != s.number && o.key != s.key));
        assert_eq!(plan.scenario(&s.key), Some(s));
    }
    for p in &plan.pilots {
        assert!(plan.pilot(&p.id).is_some());
        for s in &plan.scenarios {
            assert_eq!(
                p.blocks.iter().filter(|b| b.scenario == s.key).count(),
                1,
                "pilot {} scenario {}",
                p.id,
                s.key
            );
        }
        let mut total = 0;
        let t = plan.conditions.len();
        assert!(t >= 2);
        assert!(plan.conditions.windows(2).all(|w| w[0] < w[1]), "report order, no repeats");
        let at = |c: Condition| plan.conditions.iter().position(|x| *x == c).expect("a pair of the plan's conditions");
        for b in &p.blocks {
            assert!(plan.scenario(&b.scenario).is_some());
            let mut n = vec![vec![0usize; t]; t];
            for pair in &b.pairs {
                assert_ne!(pair.first, pair.second);
                n[at(pair.first)][at(pair.second)] += 1;
            }
            let k = n[0][1] + n[1][0];
            assert!(k > 0);
            for (i, j) in (0..t).flat_map(|i| (i + 1..t).map(move |j| (i, j))) {
                assert_eq!(n[i][j] + n[j][i], k, "pair {i}/{j}");
                assert!(n[i][j].abs_diff(n[j][i]) <= 1, "order of {i}/{j}");
            }
            total += b.pairs.len();
        }
        let seq = p.sequence();
        assert_eq!(seq.len(), total);
        for item in &seq {
            assert_eq!(p.blocks[item.block].pairs[item.index], item.pair);
            assert_eq!(p.blocks[item.block].scenario, item.scenario);
        }
    }
}

fn same_rows(a: &[ResultRow], b: &[ResultRow]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            let mut y = y.clone();
            y.line = x.line;
            *x == y
        })
}

fn check_results(rows: &[ResultRow]) {
    for r in rows {
        assert!(!r.pilot.is_empty() && !r.scenario.is_empty());
        assert_ne!(r.first, r.second);
        assert_eq!(Condition::parse(r.first.name()), Some(r.first));
        assert!(r.timestamp.as_deref() != Some(""));
        if let Some(w) = r.winner() {
            assert!(w == r.first || w == r.second);
        }
    }
    let text = to_csv(rows, true);
    let again = parse_results("again.csv", &text).unwrap_or_else(|e| panic!("to_csv wrote what parse_results refuses: {e}\n{text}"));
    assert!(same_rows(rows, &again), "round trip changed the rows:\n{rows:?}\n{again:?}\n{text}");
    // Without a header, the rows follow a header written elsewhere (the run appends them).
    let body = to_csv(rows, false);
    let text = format!("{}\n{body}", COLUMNS.join(","));
    let again = parse_results("again.csv", &text).expect("header + body parses");
    assert!(same_rows(rows, &again), "append round trip changed the rows");
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    match Plan::parse("plan.toml", &text) {
        Ok(plan) => check_plan(&plan),
        Err(e) => check_error(&e, "plan.toml", &text),
    }
    match parse_results("results.csv", &text) {
        Ok(rows) => check_results(&rows),
        Err(e) => check_error(&e, "results.csv", &text),
    }
});

//! `experiment run` on a real file, with a scripted operator and a recording stand-in for the
//! daemon's control service: the order of commands, blinding, durability and resuming.

use std::io::{BufRead, Cursor, Read};
use std::path::{Path, PathBuf};

use hexcue::commands::experiment::plan::Plan;
use hexcue::commands::experiment::{analyze_file, read_results, run_plan, MotionControl, Operator, Verdict};
use hexcue::error::Error;

fn thesis_plan() -> Plan {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/experiments/thesis.toml");
    Plan::load(&path).unwrap()
}

/// Records every command; optionally fails the n-th engage.
#[derive(Default)]
struct Recorder {
    calls: Vec<String>,
    fail_engage_at: Option<usize>,
    engaged: bool,
}

impl MotionControl for Recorder {
    fn set_tuning(&mut self, name: &str) -> Result<(), Error> {
        assert!(!self.engaged, "tuning changed while engaged");
        self.calls.push(format!("tuning {name}"));
        Ok(())
    }
    fn engage(&mut self) -> Result<(), Error> {
        let n = self.calls.iter().filter(|c| *c == "engage").count() + 1;
        self.calls.push("engage".into());
        if self.fail_engage_at == Some(n) {
            return Err(Error::runtime("engage refused: platform fault"));
        }
        self.engaged = true;
        Ok(())
    }
    fn park(&mut self) -> Result<(), Error> {
        self.calls.push("park".into());
        self.engaged = false;
        Ok(())
    }
}

/// The operator's lines for pairs `from..to` of a pilot's plan (with the Enter that opens each
/// scenario), answering verdicts from `verdicts` in turn.
fn script(plan: &Plan, pilot: &str, from: usize, to: usize, verdicts: &[&str]) -> String {
    let seq = plan.pilot(pilot).unwrap().sequence();
    let mut s = String::new();
    for (k, p) in seq.iter().enumerate().take(to).skip(from) {
        if p.index == 0 || k == from {
            s.push('\n'); // ready for the scenario's evaluation runs
        }
        s.push_str("\n\n"); // end of the first run, end of the second
        s.push_str(verdicts[k % verdicts.len()]);
        s.push('\n');
    }
    s
}

fn run(
    plan: &Plan,
    pilot: &str,
    path: &Path,
    control: &mut Recorder,
    input: &str,
) -> (Result<hexcue::commands::experiment::RunSummary, Error>, String) {
    let mut input = Cursor::new(input.as_bytes().to_vec());
    let mut output = Vec::new();
    let result = {
        let mut op = Operator::new(&mut input, &mut output);
        run_plan(plan, pilot, path, control, &mut op)
    };
    (result, String::from_utf8(output).unwrap())
}

const ANSWERS: [&str; 4] = ["1", "2", "t", "x\n2"]; // "x" is asked again

fn expected_verdict(k: usize) -> Verdict {
    match k % 4 {
        0 => Verdict::First,
        1 | 3 => Verdict::Second,
        _ => Verdict::Tie,
    }
}

#[test]
fn flies_a_whole_plan_blind_and_in_order() {
    let plan = thesis_plan();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("results.csv");
    let mut control = Recorder::default();
    let (result, output) = run(&plan, "2", &path, &mut control, &script(&plan, "2", 0, 36, &ANSWERS));
    let summary = result.unwrap();
    if std::env::var_os("HEXCUE_SHOW_CONSOLE").is_some() {
        eprintln!("{output}");
    }
    assert!(summary.complete && !summary.stopped);
    assert_eq!((summary.recorded_before, summary.recorded_now), (0, 36));

    // For each pair: tuning, engage, park, tuning, engage, park.
    let seq = plan.pilot("2").unwrap().sequence();
    assert_eq!(control.calls, expected_calls(&plan, "2"));
    // Table C.2: pilot 2 starts with scenario 5 (Windshear), N then F.
    assert_eq!(control.calls[0], "tuning n");
    assert_eq!(control.calls[3], "tuning s5-f");

    let rows = read_results(&path).unwrap();
    assert_eq!(rows.len(), 36);
    for (k, (row, p)) in rows.iter().zip(&seq).enumerate() {
        assert_eq!(row.pilot, "2");
        assert_eq!(row.scenario, p.scenario);
        assert_eq!((row.first, row.second), (p.pair.first, p.pair.second));
        assert_eq!(row.verdict, expected_verdict(k), "pair {}", k + 1);
        assert!(row.timestamp.as_deref().is_some_and(|t| t.ends_with('Z')));
    }
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("pilot,scenario,first,second,verdict,timestamp\n"));

    // The operator sees run numbers only: no condition, no tuning.
    assert!(output.contains("Run 1 of 12 (pair 1 of 36)"), "{output}");
    assert!(output.contains("1 = run 11, 2 = run 12"), "{output}");
    assert!(output.contains("Please answer 1, 2 or t"));
    for word in output.split(|c: char| !c.is_alphanumeric() && c != '-') {
        let condition = matches!(word, "N" | "F" | "C" | "Omega" | "omega" | "n" | "f" | "c");
        let tuning = word.starts_with('s') && word.contains('-');
        assert!(!condition && !tuning, "the operator saw `{word}`");
    }

    // Flying again does nothing.
    let mut again = Recorder::default();
    let (result, _) = run(&plan, "2", &path, &mut again, "");
    assert!(result.unwrap().complete);
    assert!(again.calls.is_empty());
}

#[test]
fn a_run_stopped_mid_plan_resumes_at_the_next_unanswered_pair() {
    let plan = thesis_plan();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("results.csv");
    let seq = plan.pilot("4").unwrap().sequence();

    // The script ends in pair 9, after its first run: the process dies there.
    let mut first = script(&plan, "4", 0, 8, &ANSWERS);
    first.push('\n'); // end of the first run of pair 9; then nothing
    let mut control = Recorder::default();
    let (result, _) = run(&plan, "4", &path, &mut control, &first);
    let err = result.unwrap_err();
    assert_eq!(err.exit_code(), 1);
    assert!(err.to_string().contains("before pair 9"), "{err}");
    assert_eq!(control.calls.last().unwrap(), "park", "parked on the way out");
    assert!(!control.engaged);
    let before = std::fs::read_to_string(&path).unwrap();
    assert_eq!(read_results(&path).unwrap().len(), 8);

    // Restarted: it starts with pair 9's first condition.
    let mut control = Recorder::default();
    let rest = script(&plan, "4", 8, 36, &ANSWERS);
    let (result, output) = run(&plan, "4", &path, &mut control, &rest);
    let summary = result.unwrap();
    assert!(summary.complete);
    assert_eq!((summary.recorded_before, summary.recorded_now), (8, 28));
    assert!(output.contains("8 of 36 pairs already recorded"), "{output}");
    assert!(output.contains("resuming at run 5"), "{output}"); // pair 9 = third pair of block 2
    let p9 = &seq[8];
    let number = plan.scenario(&p9.scenario).unwrap().number;
    assert_eq!(control.calls[0], format!("tuning {}", p9.pair.first.tuning(number)));

    let after = std::fs::read_to_string(&path).unwrap();
    assert!(after.starts_with(&before), "earlier verdicts intact");
    let rows = read_results(&path).unwrap();
    assert_eq!(rows.len(), 36);
    for (k, (row, p)) in rows.iter().zip(&seq).enumerate() {
        assert_eq!((row.first, row.second), (p.pair.first, p.pair.second));
        assert_eq!(row.verdict, expected_verdict(k), "pair {}", k + 1);
    }
}

/// A console whose input fails after `lines` lines.
struct Failing {
    inner: Cursor<Vec<u8>>,
    lines: usize,
}

impl Read for Failing {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.inner.read(buf)
    }
}

impl BufRead for Failing {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        self.inner.fill_buf()
    }
    fn consume(&mut self, amt: usize) {
        self.inner.consume(amt)
    }
    fn read_line(&mut self, buf: &mut String) -> std::io::Result<usize> {
        if self.lines == 0 {
            return Err(std::io::Error::other("terminal hung up"));
        }
        self.lines -= 1;
        self.inner.read_line(buf)
    }
}

#[test]
fn an_input_error_or_a_quit_loses_nothing() {
    let plan = thesis_plan();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("results.csv");
    let full = script(&plan, "1", 0, 36, &ANSWERS);
    // 1 (scenario) + 3 per pair: the input fails at the verdict of pair 4.
    let mut input = Failing {
        inner: Cursor::new(full.into_bytes()),
        lines: 1 + 3 * 3 + 2,
    };
    let mut output = Vec::new();
    let mut control = Recorder::default();
    let err = run_plan(&plan, "1", &path, &mut control, &mut Operator::new(&mut input, &mut output)).unwrap_err();
    assert!(err.to_string().contains("terminal hung up"), "{err}");
    assert_eq!(read_results(&path).unwrap().len(), 3);
    assert!(!control.engaged);

    // The operator quits (q) during the second run of pair 6.
    let mut s = script(&plan, "1", 3, 5, &ANSWERS);
    s.push_str("\nq\n");
    let (result, output) = run(&plan, "1", &path, &mut Recorder::default(), &s);
    let summary = result.unwrap();
    assert!(summary.stopped && !summary.complete);
    assert_eq!(summary.recorded_now, 2);
    assert!(output.contains("5 of 36 pairs recorded"), "{output}");
    assert_eq!(read_results(&path).unwrap().len(), 5);
}

#[test]
fn a_motion_failure_parks_and_loses_nothing() {
    let plan = thesis_plan();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("results.csv");
    let mut control = Recorder {
        fail_engage_at: Some(5), // the first run of pair 3
        ..Recorder::default()
    };
    let (result, _) = run(&plan, "3", &path, &mut control, &script(&plan, "3", 0, 36, &ANSWERS));
    assert!(result.unwrap_err().to_string().contains("platform fault"));
    assert_eq!(control.calls.last().unwrap(), "park", "parked after the failed engage");
    assert_eq!(read_results(&path).unwrap().len(), 2);
}

#[test]
fn malformed_or_foreign_results_are_refused_naming_the_line() {
    let plan = thesis_plan();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("results.csv");
    let seq = plan.pilot("1").unwrap().sequence();
    let row = |k: usize, verdict: &str| {
        format!(
            "1,{},{},{},{verdict},2012-01-01T00:00:00Z\n",
            seq[k].scenario, seq[k].pair.first, seq[k].pair.second
        )
    };
    let header = "pilot,scenario,first,second,verdict,timestamp\n";

    // A bad verdict on line 4.
    let text = format!("{header}{}{}{}", row(0, "first"), row(1, "tie"), row(2, "frist"));
    std::fs::write(&path, &text).unwrap();
    let mut control = Recorder::default();
    let (result, _) = run(&plan, "1", &path, &mut control, "\n\n\n1\n");
    let Err(Error::Input(e)) = result else {
        panic!("expected an input error")
    };
    assert_eq!(e.line, Some(4));
    assert_eq!(e.field.as_deref(), Some("verdict (column 5)"));
    assert!(control.calls.is_empty(), "nothing flown");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text, "nothing written");
    let Err(Error::Input(e)) = analyze_file(&path) else {
        panic!("analyze must refuse it too")
    };
    assert_eq!(e.line, Some(4));

    // A torn last line (a cell cut short) on line 3.
    std::fs::write(&path, format!("{header}{}1,{},N", row(0, "first"), seq[1].scenario)).unwrap();
    let (result, _) = run(&plan, "1", &path, &mut Recorder::default(), "");
    let Err(Error::Input(e)) = result else {
        panic!("expected an input error")
    };
    assert_eq!(e.line, Some(3), "{e}");

    // Rows of this pilot that are not this plan's: line 3 has pair 1 again.
    std::fs::write(&path, format!("{header}{}{}", row(0, "first"), row(0, "tie"))).unwrap();
    let (result, _) = run(&plan, "1", &path, &mut Recorder::default(), "");
    let Err(Error::Input(e)) = result else {
        panic!("expected an input error")
    };
    assert_eq!(e.line, Some(3));
    assert!(e.message.contains("not from this plan"), "{e}");

    // An unknown pilot.
    let (result, _) = run(&plan, "7", &path, &mut Recorder::default(), "");
    let Err(Error::Input(e)) = result else {
        panic!("expected an input error")
    };
    assert!(e.message.contains("pilot `7`"), "{e}");
}

/// The MPC plan flies like the thesis's: the tunings `sN-c`, `mpc` (the same in every scenario)
/// and `n`, blind, and its results analyse over its three conditions.
/// The control calls a pilot's run makes, pair by pair: tuning, engage, park for the first
/// condition, then for the second.
fn expected_calls(plan: &Plan, pilot: &str) -> Vec<String> {
    let mut expected = Vec::new();
    for p in &plan.pilot(pilot).unwrap().sequence() {
        let number = plan.scenario(&p.scenario).unwrap().number;
        for c in [p.pair.first, p.pair.second] {
            expected.push(format!("tuning {}", c.tuning(number)));
            expected.push("engage".into());
            expected.push("park".into());
        }
    }
    expected
}

#[test]
fn flies_the_mpc_plan_with_its_tunings() {
    let plan = Plan::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/experiments/mpc.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("results.csv");
    for pilot in ["1", "2", "3", "4"] {
        let mut control = Recorder::default();
        let (result, output) = run(&plan, pilot, &path, &mut control, &script(&plan, pilot, 0, 18, &ANSWERS));
        let summary = result.unwrap();
        assert!(summary.complete && summary.recorded_now == 18, "{summary:?}");
        assert_eq!(control.calls, expected_calls(&plan, pilot));
        let tunings: Vec<&String> = control.calls.iter().filter(|c| c.starts_with("tuning ")).collect();
        assert_eq!(tunings.len(), 36);
        assert_eq!(
            tunings.iter().filter(|t| t.as_str() == "tuning mpc").count(),
            12,
            "MPC twice a scenario"
        );
        assert_eq!(tunings.iter().filter(|t| t.as_str() == "tuning n").count(), 12);
        for t in &tunings {
            let name = &t["tuning ".len()..];
            let c_of_a_scenario = name.len() == 4 && name.starts_with('s') && name.ends_with("-c");
            assert!(name == "mpc" || name == "n" || c_of_a_scenario, "{name}");
        }
        assert!(output.contains("Run 1 of 6 (pair 1 of 18)"), "{output}");
        for word in output.split(|c: char| !c.is_alphanumeric() && c != '-') {
            assert!(
                !matches!(word, "MPC" | "mpc" | "Mpc" | "N" | "C" | "n" | "c"),
                "the operator saw `{word}`"
            );
        }
    }
    let rows = read_results(&path).unwrap();
    assert_eq!(rows.len(), 72);
    assert!(std::fs::read_to_string(&path).unwrap().contains(",MPC,"));
    // Over the conditions that appear, and over the plan's: the same three.
    use hexcue::commands::experiment::{analyze_file_for_plan, Condition};
    let inferred = analyze_file(&path).unwrap();
    let planned = analyze_file_for_plan(&path, &plan).unwrap();
    for report in [&inferred, &planned] {
        assert_eq!(report.conditions, [Condition::N, Condition::C, Condition::Mpc]);
        assert_eq!(report.scenarios.len(), 6);
        for s in &report.scenarios {
            assert_eq!((s.pilots, s.n, s.scores.len()), (4, 4, 3), "{}", s.name);
            assert_eq!(s.scores.iter().sum::<f64>(), 12.0, "{}", s.name);
        }
    }
    assert_eq!(inferred.to_text(), planned.to_text());
    // The thesis's plan does not compare the MPC: its conditions refuse these results, naming the
    // first line with the MPC.
    let first_mpc = rows
        .iter()
        .find(|r| r.first == Condition::Mpc || r.second == Condition::Mpc)
        .unwrap();
    let Err(Error::Input(e)) = analyze_file_for_plan(&path, &thesis_plan()) else {
        panic!("the thesis's conditions must refuse MPC results")
    };
    assert_eq!(e.line, Some(first_mpc.line), "{e}");
    assert!(e.message.starts_with("MPC is not one of the conditions of "), "{e}");
    assert!(e.message.ends_with("thesis.toml (N, F, Omega and C)"), "{e}");
}

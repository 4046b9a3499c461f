//! `hexcue report`: one self-contained HTML page for a shipped scenario, with every tuning it
//! was asked for.

use crate::common;

use hexcue::commands::report;

fn images(html: &str) -> Vec<&str> {
    html.split("data:image/png;base64,")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect()
}

#[test]
fn report_for_the_demo_scenario_has_every_tuning() {
    let config = common::config();
    let names = report::report_tunings(4);
    assert_eq!(names, ["s4-f", "s4-omega", "s4-c", "n", "mpc"]);
    let mut tunings: Vec<_> = names.iter().map(|n| common::tuning(n, &[])).collect();
    tunings.push(common::tuning("classical-s4", &[]));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // The page's OMCT is every test at every frequency (`write_report`); here three tests at two
    // frequencies keep the test short, through the same section.
    let definition = hexcue::commands::omct::Definition::builtin();
    let omct =
        hexcue::commands::omct::command::selection(&definition, &["roll".into(), "roll_to_sway".into(), "surge".into()], &[1.0, 3.981])
            .unwrap();
    let page = report::write_report_with(
        &common::root().join("scenarios/demo.csv"),
        &tunings,
        &config,
        &out,
        &hexcue::commands::fidelity::Criteria::builtin(),
        Some(&omct),
    )
    .unwrap();
    assert_eq!(page, out.join("report.html"));
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for t in &tunings {
        // A row in both fidelity tables and in the replay table (twice a row when the case label
        // is the name itself).
        let cells = html.matches(&format!("<td>{}</td>", t.name)).count();
        let per_row = if report::case_label(t) == t.name { 2 } else { 1 };
        assert_eq!(cells, 3 * per_row, "{}: {cells} cells", t.name);
    }
    for label in ["<td>F</td>", "<td>Ω</td>", "<td>C</td>", "<td>N</td>", "<td>classical-s4</td>"] {
        assert!(html.contains(label), "{label}");
    }
    // The MPC beside them: no filters for the fidelity tables, no OMCT, and its replay and
    // perceived-motion rows.
    assert_eq!(
        html.matches("<td class=\"not-filtered\"").count(),
        2,
        "the MPC's row in both fidelity tables says it has no filters"
    );
    assert!(
        html.contains("mpc (mpc): OMCT not run."),
        "the OMCT section names the MPC it leaves out"
    );
    assert!(
        html.contains("<td class=\"case\">mpc</td><td class=\"tuning\">mpc</td>"),
        "the perceived-motion table has the MPC's row"
    );
    for heading in [
        "Fidelity of the baseline filters",
        "Maximum fidelity during adaptation",
        "Replay",
        "perception error RMS",
        "flagged ticks",
    ] {
        assert!(html.contains(heading), "{heading}");
    }
    assert!(html.contains("read from figures"));
    // The OMCT beside the criteria: a row per case, adaptive ones frozen at their baselines and
    // free, with what the free measurement means; the roll test's 1 rad/s point judged by the
    // Sinacori regions, the false lateral cue by the 3-D criteria.
    let omct = &html[html.find("<h2>Objective Motion Cueing Test").expect("an OMCT section")..];
    let rows = omct.matches("<tr><td>").count();
    let measured: Vec<_> = tunings
        .iter()
        .filter(|t| t.algorithm != hexcue::config::tuning::Algorithm::Mpc)
        .collect();
    let adaptive = measured.iter().filter(|t| t.adapts()).count();
    assert_eq!(rows, measured.len() + adaptive, "the MPC has no OMCT row");
    assert_eq!(omct.matches("<td>frozen</td>").count(), adaptive);
    assert_eq!(omct.matches("<td>free</td>").count(), adaptive);
    assert!(omct.contains("has no transfer function"));
    assert!(omct.contains("2 roll") && omct.contains("8 roll_to_sway") && omct.contains("4 surge"));
    assert!(!omct.contains("1 pitch"));
    // Baseline and adapted Sinacori diagrams, the 3-D criteria, specific force, angular rate and
    // perception error, and the OMCT's gain and phase, each a PNG (its signature survives the
    // encoding).
    let imgs = images(&html);
    assert_eq!(imgs.len(), 7);
    for b in imgs {
        assert!(b.starts_with("iVBORw0KGgo"), "not a PNG");
        assert!(b.len() > 10_000);
    }
    // One page: nothing else is left in the directory.
    let left: Vec<_> = std::fs::read_dir(&out).unwrap().flatten().map(|e| e.file_name()).collect();
    assert_eq!(left, vec![std::ffi::OsString::from("report.html")]);
}

#[test]
fn report_refuses_no_tunings_and_a_missing_scenario() {
    let config = common::config();
    let tmp = tempfile::tempdir().unwrap();
    let demo = common::root().join("scenarios/demo.csv");
    let e = report::write_report(&demo, &[], &config, tmp.path()).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    let e = report::write_report(&tmp.path().join("nope.csv"), &[common::tuning("n", &[])], &config, tmp.path()).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("nope.csv"));
}

#[test]
fn case_labels_follow_the_thesis_stems() {
    for (name, label) in [
        ("s1-f", "F"),
        ("s6-omega", "Ω"),
        ("s3-c", "C"),
        ("n", "N"),
        ("classical-s1", "classical-s1"),
        ("body-frame-s4", "body-frame-s4"),
    ] {
        assert_eq!(report::case_label(&common::tuning(name, &[])), label);
    }
}

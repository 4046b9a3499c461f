//! Model predictive cueing (issue 19, docs/mpc.md): the MPC's commands inside the platform's
//! limits before the limiter, its QP solutions optimal by their KKT conditions, a forced budget
//! miss falling back to the adaptive MDA with status bit 64, and the comparison with F, Omega and
//! C on the six upsets (the table of docs/mpc.md).

use crate::common;

use hexcue::algo::mpc::{MpcCore, Source};
use hexcue::algo::platform::kinematics::leg_lengths;
use hexcue::chain::command::status_flags;
use hexcue::commands::replay::{replay_core, scenario_sample};
use hexcue::config::scenario::{Scenario, UPSETS};

/// Per tick of a scenario through a tuning: the chain's tick, and where the MPC's command came
/// from.
fn run_ticks(
    tuning: &str,
    overrides: &[&str],
    scenario: &str,
    ticks: usize,
    mut each: impl FnMut(usize, &hexcue::chain::core::MotionCore, Source),
) {
    let cfg = common::config();
    let geometry = common::geometry();
    let tuning = common::tuning(tuning, overrides);
    let flight = Scenario::load(&common::root().join(format!("scenarios/{scenario}.csv"))).unwrap();
    let period_ns = cfg.period_ns();
    let mut core = None;
    for (k, (t, row)) in flight.ticks(cfg.dt_s()).enumerate().take(ticks) {
        let sample = scenario_sample(k, t, row);
        let core = core.get_or_insert_with(|| replay_core(&tuning, &cfg, &geometry, &sample));
        core.tick(k as u64 * period_ns, Some((&sample, 0)), false);
        let source = core
            .chain
            .motion
            .active()
            .mpc
            .as_ref()
            .map_or(Source::Fallback, |m| m.core.source());
        each(k, core, source);
    }
}

#[test]
fn on_every_upset_the_mpc_commands_only_poses_the_limiter_lets_through() {
    // The six upsets side by side (a QP a tick: each run keeps a core busy). In CI the first 20 s
    // of each (entry, upset and the start of the recovery); every tick of every shipped scenario
    // (the upsets, the sweeps, the demo, ...) with HEXCUE_MPC_FULL=1 (minutes on two cores;
    // docs/mpc.md has that run's result).
    let full = std::env::var_os("HEXCUE_MPC_FULL").is_some();
    let ticks = if full { usize::MAX } else { 3600 };
    let scenarios: Vec<String> = if full {
        common::shipped_scenarios()
    } else {
        UPSETS.iter().map(|s| s.to_string()).collect()
    };
    let counts: Vec<(&str, u32, u32, u32)> = std::thread::scope(|scope| {
        let runs: Vec<_> = scenarios
            .iter()
            .map(|name| {
                let name = name.as_str();
                scope.spawn(move || {
                    let (mut mpc_ticks, mut fallbacks, mut clamped) = (0, 0, 0);
                    run_ticks("mpc", &[], name, ticks, |_, core, source| {
                        let tick = core.last.unwrap();
                        assert!(tick.cue.pose.is_finite(), "{name}: a non-finite MPC pose");
                        if source == Source::Fallback {
                            fallbacks += 1;
                            return;
                        }
                        mpc_ticks += 1;
                        let (c, l) = (tick.cue.pose.to_array(), tick.legs.pose.to_array());
                        if c.iter().zip(&l).any(|(a, b)| (a - b).abs() > 1e-9) || tick.legs.leg_flags.iter().any(|&f| f != 0) {
                            clamped += 1;
                        }
                    });
                    (name, mpc_ticks, fallbacks, clamped)
                })
            })
            .collect();
        runs.into_iter().map(|r| r.join().expect("a run panicked")).collect()
    });
    let report: String = counts
        .iter()
        .map(|(name, mpc_ticks, fallbacks, clamped)| format!("{name}: {mpc_ticks} MPC ticks, {fallbacks} fallbacks, {clamped} clamped\n"))
        .collect();
    for (name, mpc_ticks, _, clamped) in &counts {
        assert!(*mpc_ticks > 0, "{name}: the MPC never ran\n{report}");
        assert_eq!(
            *clamped, 0,
            "{name}: the limiter changed {clamped} of {mpc_ticks} MPC commands\n{report}"
        );
    }
    eprintln!("{report}");
}

#[test]
fn sampled_qp_solutions_satisfy_their_optimality_conditions() {
    let cfg = common::config();
    let geometry = common::geometry();
    let tuning = common::tuning("mpc", &[]);
    let mpc = tuning.mpc.clone().unwrap();
    // A QP of its own, rebuilt from each sampled tick's request: the check does not use the
    // solver that produced the solution, nor its status.
    let (_, solver) = MpcCore::new(&mpc, &cfg.capabilities, &geometry, cfg.dt_s());
    let mut qp = solver.qp.clone();
    let mut checked = 0;
    let mut active_seen = 0;
    for name in ["s1-severe-stall", "s3-large-roll"] {
        // Every 100th tick of the first 17 s of each: the entry into the upset and its recovery.
        run_ticks("mpc", &[], name, 3100, |k, core, _| {
            if k % 100 != 7 {
                return;
            }
            let m = core.chain.motion.active().mpc.as_ref().unwrap();
            let request = m.core.last_request();
            let solution = &m.last_solution;
            assert_eq!(solution.seq, request.seq, "{name} tick {k}: this tick's solution came");
            qp.update(request);
            let kkt = qp.kkt(&solution.u, &solution.z);
            // Clarabel stops at gap and feasibility `tolerance`; its residuals are on the same
            // (unequilibrated) data, so ten times the tolerance bounds ours.
            let tol = 10.0 * mpc.tolerance;
            assert!(
                kkt.stationarity <= tol && kkt.primal <= tol && kkt.dual <= tol && kkt.complementarity <= tol,
                "{name} tick {k}: {kkt:?} ({:?})",
                solution.outcome
            );
            let me = qp.equalities();
            active_seen += solution.z[me..qp.rows()].iter().filter(|&&z| z > 1e-6).count().min(1);
            checked += 1;
        });
    }
    assert!(checked >= 60, "{checked} ticks checked");
    assert!(active_seen > 0, "no sampled tick had an active constraint: the check never met one");
}

#[test]
fn a_forced_budget_miss_falls_back_to_the_adaptive_output_flagged_bit_64() {
    // max_iter = 1: no solve ends solved, so every tick is the fallback's, which is s1-c's MDA.
    let mut poses = Vec::new();
    run_ticks("mpc", &["mpc.max_iter=1"], "s1-severe-stall", 3000, |_, core, source| {
        let tick = core.last.unwrap();
        assert_eq!(source, Source::Fallback);
        assert_ne!(tick.status_flags & status_flags::MPC_FALLBACK, 0, "bit 64 on a fallback tick");
        poses.push(tick.cue.mda.pose);
    });
    let mut k = 0;
    run_ticks("s1-c", &[], "s1-severe-stall", 3000, |_, core, _| {
        let tick = core.last.unwrap();
        assert_eq!(tick.status_flags & status_flags::MPC_FALLBACK, 0);
        assert_eq!(tick.cue.mda.pose, poses[k], "tick {k}: the fallback is s1-c's output");
        k += 1;
    });
    assert_eq!(k, 3000);
}

#[test]
fn switches_between_the_mpc_and_its_fallback_keep_the_legs_inside_their_limits() {
    // A cap of a few iterations: some solves end solved, some not, so the command switches
    // between the MPC and the fallback (on s1's first 33 s: 3 switches, 3776 fallbacks). The legs of the commanded pose (before the
    // limiter) stay within the speed and acceleration limits across every switch.
    let cfg = common::config();
    let geometry = common::geometry();
    let dt = cfg.dt_s();
    let (mut switches, mut fallbacks, mut previous) = (0, 0, None);
    let mut legs: Vec<[f64; 6]> = Vec::new();
    run_ticks("mpc", &["mpc.max_iter=7"], "s1-severe-stall", 6000, |_, core, source| {
        let tick = core.last.unwrap();
        let fell_back = source == Source::Fallback;
        assert_eq!(tick.status_flags & status_flags::MPC_FALLBACK != 0, fell_back);
        fallbacks += fell_back as u32;
        if previous.is_some_and(|p| p != fell_back) {
            switches += 1;
        }
        previous = Some(fell_back);
        legs.push(leg_lengths(&geometry, &tick.cue.pose));
    });
    assert!(switches >= 2, "{switches} switches, {fallbacks} fallbacks: the test needs switches");
    let (v_max, a_max) = (geometry.max_speed_mps, geometry.max_accel_mps2);
    for k in 2..legs.len() {
        for (i, ((now, before), first)) in legs[k].iter().zip(&legs[k - 1]).zip(&legs[k - 2]).enumerate() {
            let v = (now - before) / dt;
            let a = (now - 2.0 * before + first) / (dt * dt);
            assert!(v.abs() <= v_max, "tick {k} leg {i}: {v} m/s");
            assert!(a.abs() <= a_max, "tick {k} leg {i}: {a} m/s²");
        }
    }
}

/// The row of docs/mpc.md's comparison table for a tuning's replay of an upset, formatted as the
/// table prints it.
fn comparison_row(scenario: &str, tuning: &str) -> String {
    let cfg = common::config();
    let geometry = common::geometry();
    let t = common::tuning(tuning, &[]);
    let flight = Scenario::load(&common::root().join(format!("scenarios/{scenario}.csv"))).unwrap();
    let run = hexcue::commands::replay::run(&t, &cfg, &geometry, &flight, false);
    let s = &run.summary;
    let v = &s["vestibular"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    format!(
        "| {scenario} | {tuning} | {:.2} | {:.2} | {:.1} | {:.1} | {} | {} |",
        f(&v["specific_force_error_rms_mps2"]),
        f(&v["angular_rate_error_rms_degps"]),
        f(&v["false_cue_s"]),
        f(&s["perception_error"]["rms"]),
        common::excursion_cells(s),
        s["limit_flag_ticks"].as_u64().unwrap_or(0)
    )
}

#[test]
fn the_comparison_table_of_docs_mpc_md_is_what_the_replays_give() {
    // Test 4 of the issue, whichever way the comparison comes out: every row of the table (F,
    // Omega, C and mpc on each upset) is recomputed from a replay and must read the same. In CI
    // one upset (the table's s4 rows: a QP a tick for 70 s of flight); all six with
    // HEXCUE_MPC_FULL=1.
    let doc = std::fs::read_to_string(common::root().join("docs/mpc.md")).unwrap();
    let upsets: Vec<&str> = if std::env::var_os("HEXCUE_MPC_FULL").is_some() {
        UPSETS.to_vec()
    } else {
        vec!["s4-rudder-hardover"]
    };
    let wanted: Vec<(String, String)> = upsets
        .iter()
        .flat_map(|&name| {
            let k = &name[1..2];
            [format!("s{k}-f"), format!("s{k}-omega"), format!("s{k}-c"), "mpc".to_string()].map(move |t| (name.to_string(), t))
        })
        .collect();
    let rows: Vec<String> = std::thread::scope(|scope| {
        let runs: Vec<_> = wanted.iter().map(|(s, t)| scope.spawn(move || comparison_row(s, t))).collect();
        runs.into_iter().map(|r| r.join().expect("a replay panicked")).collect()
    });
    let all = rows.join("\n");
    for ((scenario, tuning), row) in wanted.iter().zip(&rows) {
        let prefix = format!("| {scenario} | {tuning} |");
        let in_doc: Vec<&str> = doc.lines().filter(|l| l.starts_with(&prefix)).collect();
        assert_eq!(
            in_doc.len(),
            1,
            "docs/mpc.md has {} rows for {scenario}, {tuning}; the replays give:\n{all}",
            in_doc.len()
        );
        assert_eq!(
            in_doc[0], row,
            "docs/mpc.md's row for {scenario}, {tuning} is not what the replay gives; the replays give:\n{all}"
        );
    }
}

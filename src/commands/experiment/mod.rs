//! Paired-comparison experiments of Chapter 7: plans, verdicts and the Section 7.2 analysis.
//!
//! - [`plan`]: which ordered pairs of motion conditions each pilot flies in each scenario
//!   (Section 7.1.4; the thesis's own plan, Tables C.1-C.5, is `config/experiments/thesis.toml`;
//!   `config/experiments/mpc.toml` compares the MPC with C and N).
//! - [`run`]: flying a plan: set the tuning, engage, fly, park, twice, then ask the verdict;
//!   every verdict is on disk before the next pair starts, so a stopped run resumes.
//! - [`results`]: the results CSV (`pilot, scenario, first, second, verdict, timestamp`).
//! - [`analysis`]: the non-parametric analysis of Section 7.2.1.1 (eqs. 7.2-7.12) and the report
//!   (Tables 7.1-7.3, as text or JSON).
//! - [`bradley_terry`]: the extended Bradley-Terry model with ties and order effect
//!   (Section 7.2.1.2, eqs. 7.13-7.19, Appendix C.2).
//! - [`studentized_range`]: the studentized range distribution for infinite degrees of freedom.
//! - [`plot`]: the bar chart of total scores (Figure 7.18).

pub mod analysis;
pub mod bradley_terry;
pub mod plan;
pub mod plot;
pub mod results;
pub mod run;
pub mod studentized_range;

pub use analysis::{analyze, analyze_file, analyze_file_for_plan, Report};
pub use plan::Plan;
pub use plot::plot_scores;
pub use results::{read_results, ResultRow, Verdict};
pub use run::{run_plan, MotionControl, Operator, RunSummary};

use std::fmt;

/// The motion conditions a plan can compare: the four of the experiment (Section 7.1.3), no motion
/// (N) and the three motion drive algorithms F, Omega (written Ω in the thesis) and C, and the
/// model predictive cueing that came after it (`docs/mpc.md`), MPC.
///
/// The order of the variants is the order of every table and report: N, F, Omega, C, MPC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Condition {
    N,
    F,
    Omega,
    C,
    Mpc,
}

impl Condition {
    /// The thesis's four conditions, in the order of its tables (N, F, Ω, C): what a plan compares
    /// when it does not list its `conditions`.
    pub const THESIS: [Condition; 4] = [Condition::N, Condition::F, Condition::Omega, Condition::C];

    /// Every condition hexcue can fly, in report order: the thesis's four, then MPC.
    pub const EVERY: [Condition; 5] = [Condition::N, Condition::F, Condition::Omega, Condition::C, Condition::Mpc];

    /// The index of this condition in [`Condition::EVERY`] (for the thesis's four, also in
    /// [`Condition::THESIS`]).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name written in plans, results and reports: `N`, `F`, `Omega`, `C`, `MPC`.
    pub fn name(self) -> &'static str {
        match self {
            Condition::N => "N",
            Condition::F => "F",
            Condition::Omega => "Omega",
            Condition::C => "C",
            Condition::Mpc => "MPC",
        }
    }

    /// The symbol the thesis uses (for figures only).
    pub fn symbol(self) -> &'static str {
        match self {
            Condition::Omega => "Ω",
            other => other.name(),
        }
    }

    /// Parse a condition name. `Omega` may also be written `omega` or `Ω`; the single letters in
    /// either case; `MPC` also `mpc` or `Mpc`.
    pub fn parse(text: &str) -> Option<Condition> {
        match text.trim() {
            "N" | "n" => Some(Condition::N),
            "F" | "f" => Some(Condition::F),
            "C" | "c" => Some(Condition::C),
            "Omega" | "omega" | "OMEGA" | "Ω" | "ω" => Some(Condition::Omega),
            "MPC" | "mpc" | "Mpc" => Some(Condition::Mpc),
            _ => None,
        }
    }

    /// The tuning the daemon knows this condition by in scenario `scenario` (its number):
    /// `sN-f`, `sN-omega`, `sN-c`, `n` for no motion, and `mpc` (one tuning for every scenario).
    pub fn tuning(self, scenario: u32) -> String {
        match self {
            Condition::N => "n".to_string(),
            Condition::F => format!("s{scenario}-f"),
            Condition::Omega => format!("s{scenario}-omega"),
            Condition::C => format!("s{scenario}-c"),
            Condition::Mpc => "mpc".to_string(),
        }
    }
}

/// Conditions as a message names them: `N, F, Omega and C` (`conjunction` "and"), or
/// `N, F, Omega, C or MPC` ("or").
pub fn list_conditions(conditions: &[Condition], conjunction: &str) -> String {
    match conditions {
        [] => String::new(),
        [one] => one.name().to_string(),
        [rest @ .., last] => {
            let rest: Vec<&str> = rest.iter().map(|c| c.name()).collect();
            format!("{} {conjunction} {}", rest.join(", "), last.name())
        }
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The six scenarios of the thesis (Section 7.1.1): plan key, number, title.
pub const THESIS_SCENARIOS: [(&str, u32, &str); 6] = [
    ("severe-stall", 1, "Severe Stall"),
    ("modest-stall", 2, "Modest Stall"),
    ("large-roll", 3, "Large Roll"),
    ("rudder-hard-over", 4, "Rudder Hard-over"),
    ("windshear", 5, "Windshear"),
    ("pilot-induced-stall", 6, "Pilot Induced Stall"),
];

/// The thesis's number and title of a scenario key, if it is one of the six.
pub fn thesis_scenario(key: &str) -> Option<(u32, &'static str)> {
    THESIS_SCENARIOS.iter().find(|(k, _, _)| *k == key).map(|(_, n, t)| (*n, *t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tunings_follow_the_daemon_names() {
        assert_eq!(Condition::F.tuning(3), "s3-f");
        assert_eq!(Condition::Omega.tuning(3), "s3-omega");
        assert_eq!(Condition::C.tuning(6), "s6-c");
        assert_eq!(Condition::N.tuning(6), "n");
        assert_eq!(Condition::Mpc.tuning(1), "mpc");
        assert_eq!(Condition::Mpc.tuning(6), "mpc");
    }

    #[test]
    fn names_round_trip() {
        for c in Condition::THESIS {
            assert_eq!(Condition::parse(c.name()), Some(c));
            assert_eq!(Condition::THESIS[c.index()], c);
        }
        assert_eq!(Condition::parse("Ω"), Some(Condition::Omega));
        assert_eq!(Condition::parse("X"), None);
        for c in Condition::EVERY {
            assert_eq!(Condition::parse(c.name()), Some(c));
            assert_eq!(Condition::EVERY[c.index()], c);
        }
        assert_eq!(Condition::parse("mpc"), Some(Condition::Mpc));
        assert_eq!(Condition::Mpc.name(), "MPC");
    }

    #[test]
    fn lists_read_as_sentences() {
        assert_eq!(list_conditions(&Condition::THESIS, "and"), "N, F, Omega and C");
        assert_eq!(list_conditions(&Condition::EVERY, "or"), "N, F, Omega, C or MPC");
        assert_eq!(list_conditions(&[Condition::C, Condition::Mpc], "and"), "C and MPC");
    }

    /// Every condition of every thesis scenario is flown with a tuning that ships.
    #[test]
    fn every_tuning_ships() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/tunings");
        for (_, number, _) in THESIS_SCENARIOS {
            for c in Condition::EVERY {
                let file = dir.join(format!("{}.toml", c.tuning(number)));
                assert!(file.is_file(), "{c} in scenario {number}: {} is missing", file.display());
            }
        }
    }
}

/// `hexcue experiment`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub action: Action,
}

#[derive(clap::Subcommand, Debug)]
pub enum Action {
    /// Fly a plan with a pilot: tunings set through the control service, verdicts recorded.
    Run {
        /// The experiment plan (config/experiments/*.toml).
        #[arg(long, value_name = "FILE")]
        plan: std::path::PathBuf,
        /// The pilot's identifier, as it goes in the results.
        #[arg(long, value_name = "ID")]
        pilot: String,
        /// The results CSV (appended to, and resumed from).
        #[arg(long, value_name = "CSV")]
        results: std::path::PathBuf,
        #[command(flatten)]
        config: crate::commands::ConfigArg,
        #[command(flatten)]
        prefix: crate::commands::PrefixArg,
    },
    /// The Section 7.2 analysis of recorded verdicts.
    Analyze {
        /// The results CSV.
        #[arg(long, value_name = "CSV")]
        results: std::path::PathBuf,
        /// The plan the results were flown with: the analysis is over its conditions, and a row
        /// with another is refused. Without it, over the conditions that appear in the results.
        #[arg(long, value_name = "FILE")]
        plan: Option<std::path::PathBuf>,
        /// Print the analysis as JSON.
        #[arg(long)]
        json: bool,
        /// Draw the scores (like Figure 7.18) to this PNG.
        #[arg(long, value_name = "PNG")]
        plot: Option<std::path::PathBuf>,
    },
}

pub fn main(a: &Args) -> Result<(), crate::error::Error> {
    match &a.action {
        Action::Analyze { results, plan, json, plot } => {
            let report = match plan {
                Some(plan) => analyze_file_for_plan(results, &Plan::load(plan)?)?,
                None => analyze_file(results)?,
            };
            if *json {
                crate::commands::say(&report.to_json().to_string());
            } else {
                crate::commands::args::say_inline(&report.to_text());
            }
            if let Some(png) = plot {
                plot_scores(&report, png)?;
            }
            Ok(())
        }
        Action::Run {
            plan,
            pilot,
            results,
            config,
            prefix,
        } => {
            let config = config.load()?;
            let plan = Plan::load(plan)?;
            let mut control = crate::commands::ctl::ControlClient::connect(&prefix.resolve(&config))?;
            let stdin = std::io::stdin();
            let mut input = stdin.lock();
            let mut output = std::io::stdout();
            let mut operator = Operator::new(&mut input, &mut output);
            let summary = run_plan(&plan, pilot, results, &mut control, &mut operator)?;
            eprintln!("{summary:?}");
            Ok(())
        }
    }
}

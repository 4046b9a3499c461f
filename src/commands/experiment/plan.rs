//! Experiment plans: for each pilot and scenario, the ordered pairs of motion conditions to fly.
//!
//! Section 7.1.4: each pilot flew each scenario twelve times in six pairs (N-F, N-Ω, N-C, F-Ω,
//! F-C, Ω-C), the sequence of the pairs and the order within each pair randomised, the order of
//! the scenarios randomised per pilot (Tables C.1-C.5). A plan file says exactly that:
//!
//! ```toml
//! title = "..."                       # optional
//! conditions = ["C", "MPC", "N"]      # optional: the conditions compared (2 or more); without
//!                                     # it the thesis's four, N, F, Omega and C
//!
//! [scenarios.severe-stall]            # one table per scenario; the key names it in results
//! number = 1                          # the N of the tunings sN-f, sN-omega, sN-c
//! title = "Severe Stall"              # for the operator and the reports
//!
//! [pilots.1]                          # one table per pilot; the key is the pilot's id
//! severe-stall = "Omega/N, Omega/F, N/C, C/Omega, F/C, F/N"   # first/second, in flight order
//! large-roll   = "..."                # scenarios are flown in the order written
//! ```
//!
//! A plan is refused (naming file, line and key) unless every pilot flies every scenario, and in
//! each scenario every unordered pair of the plan's conditions equally often (the six pairs of the
//! four, once, in the thesis), a condition never against itself nor against one the plan does not
//! list, and, where a pair is flown more than once, its two orders within one of each other.

use std::path::Path;

use crate::config::document::{Document, TableReader};
use crate::error::InputError;

use super::{list_conditions, Condition};

/// A scenario of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The key of its table: the name written in the results' `scenario` column.
    pub key: String,
    /// Its number, the N of the tunings `sN-f`, `sN-omega`, `sN-c` (`n` and `mpc` are the same in
    /// every scenario).
    pub number: u32,
    /// Its title, for the operator and the reports.
    pub title: String,
}

/// One paired comparison: the condition flown first, then the one flown second.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pair {
    pub first: Condition,
    pub second: Condition,
}

/// The pairs one pilot flies in one scenario, in flight order.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub scenario: String,
    pub pairs: Vec<Pair>,
}

/// Everything one pilot flies, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotPlan {
    pub id: String,
    pub blocks: Vec<Block>,
}

/// One step of a pilot's sequence, as [`PilotPlan::sequence`] lists them.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPair {
    /// The scenario's key.
    pub scenario: String,
    /// Which block of the pilot's plan (0-based) and which pair in it (0-based).
    pub block: usize,
    pub index: usize,
    pub pair: Pair,
}

impl PilotPlan {
    /// The pilot's pairs in flight order, scenario after scenario.
    pub fn sequence(&self) -> Vec<PlannedPair> {
        self.blocks
            .iter()
            .enumerate()
            .flat_map(|(b, block)| {
                block.pairs.iter().enumerate().map(move |(i, pair)| PlannedPair {
                    scenario: block.scenario.clone(),
                    block: b,
                    index: i,
                    pair: *pair,
                })
            })
            .collect()
    }
}

/// A validated experiment plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The file it was read from (for messages).
    pub source: String,
    pub title: Option<String>,
    /// The conditions the plan compares, in report order (N, F, Omega, C, MPC; see
    /// [`Condition::EVERY`]) whatever the order written; [`Condition::THESIS`] when the plan does
    /// not list them.
    pub conditions: Vec<Condition>,
    /// The scenarios, in the order written.
    pub scenarios: Vec<Scenario>,
    /// The pilots, in the order written.
    pub pilots: Vec<PilotPlan>,
}

impl Plan {
    /// Read and validate a plan file.
    pub fn load(path: &Path) -> Result<Plan, InputError> {
        Self::from_document(&Document::read(path)?)
    }

    /// Parse and validate plan text, naming it `source` in messages.
    pub fn parse(source: &str, text: &str) -> Result<Plan, InputError> {
        Self::from_document(&Document::parse(source, text)?)
    }

    /// The plan of one pilot.
    pub fn pilot(&self, id: &str) -> Option<&PilotPlan> {
        self.pilots.iter().find(|p| p.id == id)
    }

    /// A scenario by key.
    pub fn scenario(&self, key: &str) -> Option<&Scenario> {
        self.scenarios.iter().find(|s| s.key == key)
    }

    fn from_document(doc: &Document) -> Result<Plan, InputError> {
        let root = doc.root();
        let title = root.opt_str("title")?.map(str::to_string);
        let conditions = read_conditions(&root)?;
        let scenarios = read_scenarios(&root.table("scenarios")?)?;
        if scenarios.is_empty() {
            return Err(root.error_at("scenarios", "the plan has no scenario"));
        }
        let pilots_table = root.table("pilots")?;
        root.finish()?;

        let mut pilots = Vec::new();
        for id in pilots_table.keys() {
            let table = pilots_table.table(id)?;
            let blocks = read_pilot(&table, &scenarios, &conditions)?;
            for s in &scenarios {
                if !blocks.iter().any(|b| b.scenario == s.key) {
                    return Err(pilots_table.error_at(id, format!("pilot `{id}` does not fly scenario `{}`", s.key)));
                }
            }
            table.finish()?;
            pilots.push(PilotPlan {
                id: id.to_string(),
                blocks,
            });
        }
        if pilots.is_empty() {
            return Err(root.error_at("pilots", "the plan has no pilot"));
        }
        pilots_table.finish()?;
        Ok(Plan {
            source: doc.source.clone(),
            title,
            conditions,
            scenarios,
            pilots,
        })
    }
}

/// `conditions = ["N", "MPC", ...]`: two or more distinct conditions, kept in report order.
fn read_conditions(root: &TableReader<'_>) -> Result<Vec<Condition>, InputError> {
    let Some(names) = root.opt_str_array("conditions")? else {
        return Ok(Condition::THESIS.to_vec());
    };
    let mut conditions: Vec<Condition> = Vec::new();
    for name in names {
        let c = Condition::parse(name).ok_or_else(|| {
            root.error_at(
                "conditions",
                format!(
                    "unknown condition `{}` (expected {})",
                    name.trim(),
                    list_conditions(&Condition::EVERY, "or")
                ),
            )
        })?;
        if conditions.contains(&c) {
            return Err(root.error_at("conditions", format!("`{c}` is listed twice")));
        }
        conditions.push(c);
    }
    if conditions.len() < 2 {
        return Err(root.error_at(
            "conditions",
            format!("a plan compares at least two conditions, found {}", conditions.len()),
        ));
    }
    conditions.sort();
    Ok(conditions)
}

fn read_scenarios(table: &TableReader<'_>) -> Result<Vec<Scenario>, InputError> {
    let mut scenarios: Vec<Scenario> = Vec::new();
    for key in table.keys() {
        let s = table.table(key)?;
        let number = s.i64("number")?;
        if !(1..=999).contains(&number) {
            return Err(s.error_at("number", format!("must be 1 to 999, found {number}")));
        }
        let number = number as u32;
        if let Some(other) = scenarios.iter().find(|o| o.number == number) {
            return Err(s.error_at("number", format!("scenario `{}` already has number {number}", other.key)));
        }
        let title = s.str("title")?.to_string();
        s.finish()?;
        scenarios.push(Scenario {
            key: key.to_string(),
            number,
            title,
        });
    }
    table.finish()?;
    Ok(scenarios)
}

fn read_pilot(table: &TableReader<'_>, scenarios: &[Scenario], conditions: &[Condition]) -> Result<Vec<Block>, InputError> {
    let mut blocks = Vec::new();
    for key in table.keys() {
        let text = table.str(key)?;
        if !scenarios.iter().any(|s| s.key == key) {
            let known: Vec<&str> = scenarios.iter().map(|s| s.key.as_str()).collect();
            return Err(table.error_at(key, format!("unknown scenario (the plan's scenarios: {})", known.join(", "))));
        }
        let pairs = parse_pairs(text, conditions).map_err(|m| table.error_at(key, m))?;
        check_block(&pairs, conditions).map_err(|m| table.error_at(key, m))?;
        blocks.push(Block {
            scenario: key.to_string(),
            pairs,
        });
    }
    Ok(blocks)
}

/// `"Omega/N, Omega/F, ..."`: first/second, comma-separated, of the plan's `conditions`.
fn parse_pairs(text: &str, conditions: &[Condition]) -> Result<Vec<Pair>, String> {
    let mut pairs = Vec::new();
    for (k, item) in text.split(',').enumerate() {
        let item = item.trim();
        let (a, b) = item
            .split_once('/')
            .ok_or_else(|| format!("pair {} `{item}`: expected FIRST/SECOND, e.g. \"N/Omega\"", k + 1))?;
        let cond = |s: &str| {
            let c = Condition::parse(s).ok_or_else(|| {
                format!(
                    "pair {} `{item}`: unknown condition `{}` (expected {})",
                    k + 1,
                    s.trim(),
                    list_conditions(conditions, "or")
                )
            })?;
            if conditions.contains(&c) {
                Ok(c)
            } else {
                Err(format!(
                    "pair {} `{item}`: {c} is not one of the plan's conditions ({}; a plan that \
                     compares others lists them in `conditions`)",
                    k + 1,
                    list_conditions(conditions, "and")
                ))
            }
        };
        let pair = Pair {
            first: cond(a)?,
            second: cond(b)?,
        };
        if pair.first == pair.second {
            return Err(format!("pair {} `{item}`: a condition cannot be compared with itself", k + 1));
        }
        pairs.push(pair);
    }
    Ok(pairs)
}

/// Every unordered pair of the plan's conditions equally often; orders within one of each other.
/// The pairs are of `conditions` (checked by [`parse_pairs`]).
fn check_block(pairs: &[Pair], conditions: &[Condition]) -> Result<(), String> {
    let k = conditions.len();
    let at = |c: Condition| conditions.iter().position(|x| *x == c).expect("a condition of the plan");
    let mut ordered = vec![vec![0usize; k]; k];
    for p in pairs {
        ordered[at(p.first)][at(p.second)] += 1;
    }
    let all = conditions;
    let count = |i: usize, j: usize| ordered[i][j] + ordered[j][i];
    let pairs_of = || (0..k).flat_map(move |i| (i + 1..k).map(move |j| (i, j)));
    for (i, j) in pairs_of() {
        if count(i, j) == 0 {
            return Err(format!(
                "the pair {}/{} is never flown (every pair of {} must be)",
                all[i],
                all[j],
                list_conditions(conditions, "and")
            ));
        }
    }
    let times = count(0, 1);
    for (i, j) in pairs_of() {
        let c = count(i, j);
        if c != times {
            return Err(format!(
                "the pair {}/{} is flown {c} times but {}/{} {times} times (every pair must be \
                 flown equally often)",
                all[i], all[j], all[0], all[1]
            ));
        }
    }
    for (i, j) in pairs_of() {
        if ordered[i][j].abs_diff(ordered[j][i]) > 1 {
            return Err(format!(
                "the pair {}/{} is flown {} times in one order and {} in the other (the \
                 orders must balance)",
                all[i], all[j], ordered[i][j], ordered[j][i]
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const THESIS: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/config/experiments/thesis.toml"));

    fn small(pilot_line: &str) -> String {
        format!("[scenarios.roll]\nnumber = 3\ntitle = \"Large Roll\"\n\n[pilots.1]\n{pilot_line}\n")
    }

    #[test]
    fn the_thesis_plan_loads() {
        let plan = Plan::parse("thesis.toml", THESIS).unwrap();
        assert_eq!(plan.scenarios.len(), 6);
        assert_eq!(plan.pilots.len(), 5);
        let keys: Vec<(&str, u32)> = plan.scenarios.iter().map(|s| (s.key.as_str(), s.number)).collect();
        let expected: Vec<(&str, u32)> = super::super::THESIS_SCENARIOS.iter().map(|(k, n, _)| (*k, *n)).collect();
        assert_eq!(keys, expected);
        for p in &plan.pilots {
            assert_eq!(p.sequence().len(), 36);
        }
        // Table C.1, pilot 1: scenario order 1 3 5 2 4 6; the first pair of scenario 1 is Ω-N.
        let p1 = plan.pilot("1").unwrap();
        let order: Vec<&str> = p1.blocks.iter().map(|b| b.scenario.as_str()).collect();
        assert_eq!(
            order,
            [
                "severe-stall",
                "large-roll",
                "windshear",
                "modest-stall",
                "rudder-hard-over",
                "pilot-induced-stall"
            ]
        );
        assert_eq!(
            p1.blocks[0].pairs[0],
            Pair {
                first: Condition::Omega,
                second: Condition::N
            }
        );
        // Table C.5, pilot 5: scenario order 6 5 4 3 2 1; the last pair of scenario 1 is N-Ω.
        let p5 = plan.pilot("5").unwrap();
        assert_eq!(p5.blocks[0].scenario, "pilot-induced-stall");
        assert_eq!(
            p5.blocks[5].pairs[5],
            Pair {
                first: Condition::N,
                second: Condition::Omega
            }
        );
    }

    #[test]
    fn a_good_small_plan_loads() {
        let plan = Plan::parse("p.toml", &small("roll = \"N/F, Omega/C, F/Omega, C/N, N/Omega, F/C\"")).unwrap();
        assert_eq!(plan.pilot("1").unwrap().blocks[0].pairs.len(), 6);
    }

    fn refusal(text: &str) -> String {
        Plan::parse("p.toml", text).unwrap_err().to_string()
    }

    #[test]
    fn a_missing_pair_is_refused_with_its_line() {
        let e = refusal(&small("roll = \"N/F, Omega/C, F/Omega, C/N, N/Omega, N/F\""));
        assert!(e.starts_with("p.toml:6: pilots.1.roll: "), "{e}");
        assert!(e.contains("F/C is never flown"), "{e}");
    }

    #[test]
    fn an_unknown_condition_is_refused_with_its_line() {
        let e = refusal(&small("roll = \"N/F, Omega/X, F/Omega, C/N, N/Omega, F/C\""));
        assert!(e.starts_with("p.toml:6: pilots.1.roll: pair 2"), "{e}");
        assert!(e.contains("unknown condition `X`"), "{e}");
    }

    #[test]
    fn a_self_pair_is_refused() {
        let e = refusal(&small("roll = \"N/N, Omega/C, F/Omega, C/N, N/Omega, F/C\""));
        assert!(e.contains("p.toml:6:") && e.contains("itself"), "{e}");
    }

    #[test]
    fn an_unknown_scenario_is_refused() {
        let e = refusal(&small("rol = \"N/F, Omega/C, F/Omega, C/N, N/Omega, F/C\""));
        assert!(e.starts_with("p.toml:6: pilots.1.rol: unknown scenario"), "{e}");
    }

    #[test]
    fn a_scenario_not_flown_is_refused() {
        let text = small("roll = \"N/F, Omega/C, F/Omega, C/N, N/Omega, F/C\"")
            .replace("[pilots.1]", "[scenarios.wind]\nnumber = 5\ntitle = \"Windshear\"\n\n[pilots.1]");
        let e = refusal(&text);
        assert!(e.contains("does not fly scenario `wind`"), "{e}");
        assert!(e.starts_with("p.toml:9:"), "{e}");
    }

    #[test]
    fn unbalanced_and_unknown_keys_are_refused() {
        let e = refusal(&small(
            "roll = \"N/F, N/F, Omega/C, C/Omega, F/Omega, Omega/F, C/N, N/C, N/Omega, Omega/N, F/C, C/F, N/F, N/F\"",
        ));
        assert!(e.contains("flown equally often") || e.contains("balance"), "{e}");
        let e = refusal(&small(
            "roll = \"N/F, F/N, Omega/C, C/Omega, F/Omega, Omega/F, C/N, N/C, N/Omega, Omega/N, C/F, C/F\"",
        ));
        assert!(e.contains("F/C is flown 0 times in one order and 2"), "{e}");
        let e = refusal(&small("roll = \"N/F\"").replace("title", "colour = 1\ntitle"));
        assert_eq!(e, "p.toml:3: scenarios.roll.colour: unknown key");
        let e = refusal("[scenarios.roll]\nnumber = 3\ntitle = \"x\"\n[pilots]\n");
        assert!(e.contains("no pilot"), "{e}");
        let e = refusal(&small("roll = 7"));
        assert!(e.starts_with("p.toml:6: pilots.1.roll: expected a string"), "{e}");
    }

    /// `small` with a `conditions` line at the top: the pilot's line is then line 7.
    fn with_conditions(conditions: &str, pilot_line: &str) -> String {
        format!("conditions = {conditions}\n{}", small(pilot_line))
    }

    #[test]
    fn a_plan_lists_its_conditions() {
        let plan = Plan::parse(
            "p.toml",
            &with_conditions("[\"MPC\", \"N\", \"C\"]", "roll = \"C/MPC, N/C, MPC/N\""),
        )
        .unwrap();
        // Kept in report order, whatever the order written.
        assert_eq!(plan.conditions, [Condition::N, Condition::C, Condition::Mpc]);
        let pairs = &plan.pilot("1").unwrap().blocks[0].pairs;
        assert_eq!(
            pairs[0],
            Pair {
                first: Condition::C,
                second: Condition::Mpc
            }
        );
        assert_eq!(pairs.len(), 3);
        // All five, each pair once.
        let five = "roll = \"N/F, Omega/C, F/Omega, C/N, N/Omega, F/C, MPC/N, F/MPC, MPC/Omega, C/MPC\"";
        let plan = Plan::parse("p.toml", &with_conditions("[\"N\", \"F\", \"Omega\", \"C\", \"MPC\"]", five)).unwrap();
        assert_eq!(plan.conditions, Condition::EVERY);
        // Two are enough.
        let plan = Plan::parse("p.toml", &with_conditions("[\"mpc\", \"c\"]", "roll = \"MPC/C, C/MPC\"")).unwrap();
        assert_eq!(plan.conditions, [Condition::C, Condition::Mpc]);
        // Without the key, the thesis's four.
        let plan = Plan::parse("p.toml", &small("roll = \"N/F, Omega/C, F/Omega, C/N, N/Omega, F/C\"")).unwrap();
        assert_eq!(plan.conditions, Condition::THESIS);
    }

    #[test]
    fn a_missing_pair_of_the_plans_conditions_is_refused() {
        let e = refusal(&with_conditions("[\"C\", \"MPC\", \"N\"]", "roll = \"C/MPC, N/C, C/N, MPC/N\""));
        assert_eq!(
            e,
            "p.toml:7: pilots.1.roll: the pair N/MPC is flown 1 times but N/C 2 times (every pair \
             must be flown equally often)"
        );
        let e = refusal(&with_conditions("[\"C\", \"MPC\", \"N\"]", "roll = \"C/MPC, N/C\""));
        assert_eq!(
            e,
            "p.toml:7: pilots.1.roll: the pair N/MPC is never flown (every pair of N, C and MPC \
             must be)"
        );
        let e = refusal(&with_conditions("[\"C\", \"MPC\", \"N\"]", "roll = \"MPC/MPC, C/MPC, N/C, MPC/N\""));
        assert!(
            e.starts_with("p.toml:7: pilots.1.roll: pair 1 `MPC/MPC`") && e.contains("itself"),
            "{e}"
        );
    }

    #[test]
    fn a_condition_outside_the_plans_list_is_refused_naming_pilot_scenario_and_pair() {
        // The thesis's default four: MPC needs `conditions`.
        let e = refusal(&small("roll = \"N/F, Omega/C, F/Omega, C/N, N/Omega, F/MPC\""));
        assert_eq!(
            e,
            "p.toml:6: pilots.1.roll: pair 6 `F/MPC`: MPC is not one of the plan's conditions (N, \
             F, Omega and C; a plan that compares others lists them in `conditions`)"
        );
        let e = refusal(&with_conditions("[\"C\", \"MPC\", \"N\"]", "roll = \"C/MPC, F/C, MPC/N\""));
        assert!(
            e.starts_with("p.toml:7: pilots.1.roll: pair 2 `F/C`: F is not one of the plan's conditions (N, C and MPC;"),
            "{e}"
        );
        // A name no condition has.
        let e = refusal(&with_conditions("[\"C\", \"MPC\", \"N\"]", "roll = \"C/MPC, N/C, MPX/N\""));
        assert_eq!(
            e,
            "p.toml:7: pilots.1.roll: pair 3 `MPX/N`: unknown condition `MPX` (expected N, C or MPC)"
        );
    }

    #[test]
    fn a_bad_conditions_list_is_refused_with_its_line() {
        let line = "roll = \"C/MPC, N/C, MPC/N\"";
        let e = refusal(&with_conditions("[\"C\", \"MPX\", \"N\"]", line));
        assert_eq!(e, "p.toml:1: conditions: unknown condition `MPX` (expected N, F, Omega, C or MPC)");
        let e = refusal(&with_conditions("[\"C\", \"MPC\", \"c\"]", line));
        assert_eq!(e, "p.toml:1: conditions: `C` is listed twice");
        let e = refusal(&with_conditions("[\"MPC\"]", line));
        assert_eq!(e, "p.toml:1: conditions: a plan compares at least two conditions, found 1");
        let e = refusal(&with_conditions("[]", line));
        assert!(e.contains("at least two conditions, found 0"), "{e}");
        let e = refusal(&with_conditions("\"C, MPC, N\"", line));
        assert_eq!(e, "p.toml:1: conditions: expected an array of strings, found a string");
        let e = refusal(&with_conditions("[\"C\", 3]", line));
        assert_eq!(e, "p.toml:1: conditions: expected a string, found an integer");
    }
}

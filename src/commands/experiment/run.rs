//! Flying a plan (Section 7.1.4).
//!
//! For each pair: set the first condition's tuning, engage, let the pilot fly, park; the same for
//! the second; then ask the verdict (first, second, tie). The operator sees run numbers only,
//! never a condition or a tuning name, so nothing the pilot might see or hear gives the condition
//! away. Each verdict is appended to the results file and flushed to disk (fsync) before the next
//! pair starts, so a crash loses nothing; run again with the same plan, pilot and file and it
//! resumes at the first pair without a verdict.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, Write};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::{io_error, Error, InputError};

use super::plan::{Plan, PlannedPair};
use super::results::{parse_results, to_csv, ResultRow, Verdict, COLUMNS};
use super::Condition;

/// What the experiment needs of the motion system: the daemon's control service, or a stand-in.
pub trait MotionControl {
    /// Select the tuning (by the daemon's name: `sN-f`, `sN-omega`, `sN-c`, `n`, `mpc`), while
    /// parked.
    fn set_tuning(&mut self, name: &str) -> Result<(), Error>;
    /// Move from the park position into motion.
    fn engage(&mut self) -> Result<(), Error>;
    /// Return to the start-up (park) position.
    fn park(&mut self) -> Result<(), Error>;
}

/// The operator's console: prompts go to `output`, answers come from `input`, a line each.
/// `q` or `quit` at any prompt stops the run cleanly (parked, nothing lost).
pub struct Operator<'a> {
    input: &'a mut dyn BufRead,
    output: &'a mut dyn Write,
}

enum Answer {
    Line(String),
    Quit,
    Ended,
}

impl<'a> Operator<'a> {
    pub fn new(input: &'a mut dyn BufRead, output: &'a mut dyn Write) -> Self {
        Self { input, output }
    }

    fn say(&mut self, text: &str) -> Result<(), Error> {
        writeln!(self.output, "{text}")
            .and_then(|_| self.output.flush())
            .map_err(|e| Error::runtime(format!("operator console: {e}")))
    }

    fn ask(&mut self, prompt: &str) -> Result<Answer, Error> {
        write!(self.output, "{prompt} ")
            .and_then(|_| self.output.flush())
            .map_err(|e| Error::runtime(format!("operator console: {e}")))?;
        let mut line = String::new();
        let n = self
            .input
            .read_line(&mut line)
            .map_err(|e| Error::runtime(format!("operator console: {e}")))?;
        if n == 0 {
            return Ok(Answer::Ended);
        }
        let line = line.trim().to_string();
        if line.eq_ignore_ascii_case("q") || line.eq_ignore_ascii_case("quit") {
            return Ok(Answer::Quit);
        }
        Ok(Answer::Line(line))
    }
}

/// What a call of [`run_plan`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub pilot: String,
    /// Pairs in the pilot's plan.
    pub total_pairs: usize,
    /// Pairs already in the results file when the run started.
    pub recorded_before: usize,
    /// Pairs recorded by this run.
    pub recorded_now: usize,
    /// Whether every pair of the pilot's plan now has a verdict.
    pub complete: bool,
    /// Whether the operator stopped the run (`q`).
    pub stopped: bool,
}

/// The results file, opened for appending: each row is written and fsynced at once.
struct ResultsFile {
    file: File,
    path: std::path::PathBuf,
}

impl ResultsFile {
    /// Open `path`, creating it with its header, and return it with the rows already in it.
    fn open(path: &Path) -> Result<(ResultsFile, Vec<ResultRow>), Error> {
        let source = path.display().to_string();
        let existed = path.exists();
        let text = if existed {
            std::fs::read_to_string(path).map_err(|e| io_error(path, e))?
        } else {
            String::new()
        };
        let rows = parse_results(&source, &text)?;
        if !text.trim().is_empty() {
            let header = text.lines().next().unwrap_or("");
            let names: Vec<&str> = header.split(',').map(str::trim).collect();
            if names != COLUMNS {
                return Err(
                    InputError::new(source, format!("the header must be `{}` to append to this file", COLUMNS.join(",")))
                        .at_line(1)
                        .into(),
                );
            }
        }
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| io_error(path, e))?;
        let mut me = ResultsFile {
            file: file.try_clone().map_err(|e| io_error(path, e))?,
            path: path.to_path_buf(),
        };
        if text.trim().is_empty() {
            me.append(&to_csv(&[], true))?;
            if !existed {
                sync_parent(path);
            }
        } else if !text.ends_with('\n') {
            // A last line without its end (written by hand, say): end it before appending.
            file.write_all(b"\n").map_err(|e| io_error(path, e))?;
        }
        Ok((me, rows))
    }

    fn append(&mut self, text: &str) -> Result<(), Error> {
        self.file
            .write_all(text.as_bytes())
            .and_then(|_| self.file.sync_all())
            .map_err(|e| io_error(&self.path, e))
    }
}

/// Make the new file's directory entry durable too (best effort: not every filesystem allows
/// opening a directory).
fn sync_parent(path: &Path) {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if let Ok(dir) = File::open(parent) {
        let _ = dir.sync_all();
    }
}

/// The current time, RFC 3339, UTC, to the second.
pub fn timestamp_now() -> String {
    let secs = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    rfc3339(secs)
}

fn rfc3339(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

enum Step {
    Done,
    Quit,
}

/// Fly the pilot's plan, appending each verdict to `results` as it is given; resume where the
/// file stops. Refused as bad input: an unknown pilot, a malformed results file (naming its line
/// and column), or recorded comparisons of this pilot that are not the plan's (naming the line).
/// If the operator's input ends, or the motion system fails, the platform is parked and an error
/// returned; every verdict given so far is on disk.
pub fn run_plan(
    plan: &Plan,
    pilot_id: &str,
    results: &Path,
    control: &mut dyn MotionControl,
    operator: &mut Operator<'_>,
) -> Result<RunSummary, Error> {
    let pilot = plan.pilot(pilot_id).ok_or_else(|| {
        let known: Vec<&str> = plan.pilots.iter().map(|p| p.id.as_str()).collect();
        InputError::new(
            "command line",
            format!("pilot `{pilot_id}` is not in {} (its pilots: {})", plan.source, known.join(", ")),
        )
        .field("--pilot")
    })?;
    let sequence = pilot.sequence();
    let (mut file, rows) = ResultsFile::open(results)?;
    let mine: Vec<&ResultRow> = rows.iter().filter(|r| r.pilot == pilot_id).collect();
    let source = results.display().to_string();
    for (k, row) in mine.iter().enumerate() {
        let Some(planned) = sequence.get(k) else {
            return Err(InputError::new(
                source,
                format!(
                    "pilot `{pilot_id}` has more comparisons here than the {} of {}",
                    sequence.len(),
                    plan.source
                ),
            )
            .at_line(row.line)
            .into());
        };
        if row.scenario != planned.scenario || row.first != planned.pair.first || row.second != planned.pair.second {
            return Err(InputError::new(
                source,
                format!(
                    "comparison {} of pilot `{pilot_id}` is {}/{} in `{}`, but {} plans {}/{} in \
                     `{}`: these results are not from this plan",
                    k + 1,
                    row.first,
                    row.second,
                    row.scenario,
                    plan.source,
                    planned.pair.first,
                    planned.pair.second,
                    planned.scenario
                ),
            )
            .at_line(row.line)
            .into());
        }
    }
    let done = mine.len();
    let mut summary = RunSummary {
        pilot: pilot_id.to_string(),
        total_pairs: sequence.len(),
        recorded_before: done,
        recorded_now: 0,
        complete: done == sequence.len(),
        stopped: false,
    };
    if summary.complete {
        operator.say(&format!(
            "Pilot {pilot_id}: all {} pairs already have a verdict in {source}.",
            sequence.len()
        ))?;
        return Ok(summary);
    }
    if done == 0 {
        operator.say(&format!(
            "Pilot {pilot_id}: {} pairs in {} scenarios. Verdicts go to {source}. \
             Answer q at any prompt to stop; run again to resume.",
            sequence.len(),
            pilot.blocks.len()
        ))?;
    } else {
        operator.say(&format!(
            "Pilot {pilot_id}: {done} of {} pairs already recorded in {source}; resuming at pair \
             {}.",
            sequence.len(),
            done + 1
        ))?;
    }

    let mut current_block = None;
    for (k, planned) in sequence.iter().enumerate().skip(done) {
        if current_block != Some(planned.block) {
            current_block = Some(planned.block);
            let title = plan
                .scenario(&planned.scenario)
                .map(|s| s.title.as_str())
                .unwrap_or(&planned.scenario);
            let runs = 2 * pilot.blocks[planned.block].pairs.len();
            operator.say(&format!(
                "\nScenario {} of {}: {title}. {runs} evaluation runs in {} pairs{}.",
                planned.block + 1,
                pilot.blocks.len(),
                runs / 2,
                if planned.index > 0 {
                    format!(", resuming at run {}", 2 * planned.index + 1)
                } else {
                    String::new()
                }
            ))?;
            match operator.ask("Press Enter when the pilot is ready for the evaluation runs:")? {
                Answer::Line(_) => {}
                Answer::Quit => {
                    summary.stopped = true;
                    break;
                }
                Answer::Ended => return Err(ended(k, &summary, &source)),
            }
        }
        let pairs_in_block = pilot.blocks[planned.block].pairs.len();
        match fly_pair(plan, planned, k, sequence.len(), pairs_in_block, control, operator)? {
            Flown::Verdict(verdict) => {
                let row = ResultRow {
                    line: 0,
                    pilot: pilot_id.to_string(),
                    scenario: planned.scenario.clone(),
                    first: planned.pair.first,
                    second: planned.pair.second,
                    verdict,
                    timestamp: Some(timestamp_now()),
                };
                file.append(&to_csv(&[row], false))?;
                summary.recorded_now += 1;
                operator.say(&format!("Verdict recorded: pair {} of {}.", k + 1, sequence.len()))?;
            }
            Flown::Stop(Step::Quit) => {
                summary.stopped = true;
                break;
            }
            Flown::Stop(Step::Done) => return Err(ended(k, &summary, &source)),
        }
    }
    summary.complete = summary.recorded_before + summary.recorded_now == summary.total_pairs;
    if summary.complete {
        operator.say(&format!("Pilot {pilot_id}: all {} pairs recorded.", summary.total_pairs))?;
    } else {
        operator.say(&format!(
            "Stopped. {} of {} pairs recorded; run again to resume.",
            summary.recorded_before + summary.recorded_now,
            summary.total_pairs
        ))?;
    }
    Ok(summary)
}

fn ended(k: usize, summary: &RunSummary, source: &str) -> Error {
    Error::runtime(format!(
        "the operator's input ended before pair {} of pilot {} had a verdict; {} pairs are \
         recorded in {source}: run again to resume",
        k + 1,
        summary.pilot,
        summary.recorded_before + summary.recorded_now
    ))
}

enum Flown {
    Verdict(Verdict),
    Stop(Step),
}

/// One run: tuning, engage, fly until the operator says it is over, park. The platform is parked
/// on every way out once it was engaged.
fn fly_run(tuning: &str, announce: &str, control: &mut dyn MotionControl, operator: &mut Operator<'_>) -> Result<Option<Step>, Error> {
    control.set_tuning(tuning)?;
    if let Err(e) = control.engage() {
        // It may have moved before failing: park, best effort, and report the engage failure.
        let _ = control.park();
        return Err(e);
    }
    let answer = operator
        .say(announce)
        .and_then(|_| operator.ask("Press Enter when the aircraft is recovered and the run is over:"));
    let parked = control.park();
    let answer = answer?;
    parked?;
    Ok(match answer {
        Answer::Line(_) => None,
        Answer::Quit => Some(Step::Quit),
        Answer::Ended => Some(Step::Done),
    })
}

fn fly_pair(
    plan: &Plan,
    planned: &PlannedPair,
    k: usize,
    total: usize,
    pairs_in_block: usize,
    control: &mut dyn MotionControl,
    operator: &mut Operator<'_>,
) -> Result<Flown, Error> {
    let number = plan
        .scenario(&planned.scenario)
        .map(|s| s.number)
        .expect("the plan's pairs name its scenarios");
    let runs = [2 * planned.index + 1, 2 * planned.index + 2];
    let of = 2 * pairs_in_block;
    let conditions: [Condition; 2] = [planned.pair.first, planned.pair.second];
    for (run, condition) in runs.iter().zip(conditions) {
        let announce = format!(
            "Run {run} of {of} (pair {} of {total}): the platform is engaged. Have the pilot fly \
             the scenario.",
            k + 1
        );
        if let Some(stop) = fly_run(&condition.tuning(number), &announce, control, operator)? {
            return Ok(Flown::Stop(stop));
        }
    }
    let prompt = format!(
        "Which run had the higher motion fidelity? 1 = run {}, 2 = run {}, t = tie:",
        runs[0], runs[1]
    );
    loop {
        match operator.ask(&prompt)? {
            Answer::Line(line) => match line.to_ascii_lowercase().as_str() {
                "1" | "first" => return Ok(Flown::Verdict(Verdict::First)),
                "2" | "second" => return Ok(Flown::Verdict(Verdict::Second)),
                "t" | "tie" | "0" | "=" => return Ok(Flown::Verdict(Verdict::Tie)),
                _ => operator.say("Please answer 1, 2 or t (or q to stop).")?,
            },
            Answer::Quit => return Ok(Flown::Stop(Step::Quit)),
            Answer::Ended => return Ok(Flown::Stop(Step::Done)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_dates() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339(1_700_000_000), "2023-11-14T22:13:20Z");
    }
}

//! The results CSV: one row per paired comparison.
//!
//! Columns (matched by name, in any order; other columns are ignored):
//! `pilot, scenario, first, second, verdict` and, as [`run_plan`](super::run_plan) writes it,
//! `timestamp` (RFC 3339, UTC). `first` and `second` are conditions (`N`, `F`, `Omega`, `C`, `MPC`) in
//! the order flown; `verdict` is `first`, `second` or `tie`: the condition whose motion fidelity
//! the pilot rated higher, or a tie (Section 7.1.4). A malformed file is refused naming its line
//! and column.

use std::fmt;
use std::path::Path;

use crate::error::{Error, InputError};

use super::Condition;

/// The pilot's rating of a pair (Section 7.1.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The fidelity of the first case was higher.
    First,
    /// The fidelity of the second case was higher.
    Second,
    /// The two were tied.
    Tie,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::First => "first",
            Verdict::Second => "second",
            Verdict::Tie => "tie",
        }
    }

    pub fn parse(text: &str) -> Option<Verdict> {
        match text.trim() {
            "first" => Some(Verdict::First),
            "second" => Some(Verdict::Second),
            "tie" => Some(Verdict::Tie),
            _ => None,
        }
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The columns written, in this order.
pub const COLUMNS: [&str; 6] = ["pilot", "scenario", "first", "second", "verdict", "timestamp"];

/// One comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultRow {
    /// The line of the file it was read from (0 for a row not read from a file).
    pub line: usize,
    pub pilot: String,
    pub scenario: String,
    pub first: Condition,
    pub second: Condition,
    pub verdict: Verdict,
    pub timestamp: Option<String>,
}

impl ResultRow {
    /// The condition preferred, or `None` for a tie.
    pub fn winner(&self) -> Option<Condition> {
        match self.verdict {
            Verdict::First => Some(self.first),
            Verdict::Second => Some(self.second),
            Verdict::Tie => None,
        }
    }

    /// The row as CSV fields, in [`COLUMNS`] order.
    pub fn fields(&self) -> [String; 6] {
        [
            self.pilot.clone(),
            self.scenario.clone(),
            self.first.name().to_string(),
            self.second.name().to_string(),
            self.verdict.name().to_string(),
            self.timestamp.clone().unwrap_or_default(),
        ]
    }
}

/// Read a results file. A file that cannot be read, or is malformed, is bad input.
pub fn read_results(path: &Path) -> Result<Vec<ResultRow>, Error> {
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(source.clone(), format!("cannot read: {e}")))?;
    Ok(parse_results(&source, &text)?)
}

fn column_error(source: &str, line: usize, column: &str, index: usize, msg: String) -> InputError {
    InputError::new(source, msg)
        .at_line(line)
        .field(format!("{column} (column {})", index + 1))
}

/// Parse results text, naming it `source` in messages. An empty text (or a header alone) has no
/// rows.
pub fn parse_results(source: &str, text: &str) -> Result<Vec<ResultRow>, InputError> {
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let csv_error = |e: csv::Error| {
        let line = e.position().map(|p| p.line() as usize).unwrap_or(1);
        let message = match e.kind() {
            csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
                format!("expected {expected_len} fields (as in the header), found {len}")
            }
            csv::ErrorKind::Utf8 { .. } => "not valid UTF-8".to_string(),
            _ => format!("not valid CSV: {e}"),
        };
        InputError::new(source, message).at_line(line)
    };
    let header = reader.headers().map_err(csv_error)?.clone();
    let mut index = [None; 6];
    for (k, name) in header.iter().enumerate() {
        if let Some(c) = COLUMNS.iter().position(|c| *c == name) {
            if index[c].is_some() {
                return Err(column_error(source, 1, name, k, "this column appears twice".into()));
            }
            index[c] = Some(k);
        }
    }
    for (c, name) in COLUMNS.iter().enumerate().take(5) {
        if index[c].is_none() {
            return Err(InputError::new(
                source,
                format!(
                    "missing column `{name}` (the header must name pilot, scenario, first, \
                     second, verdict)"
                ),
            )
            .at_line(1));
        }
    }
    let col = |c: usize| index[c].expect("checked");

    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_error)?;
        let line = record.position().map(|p| p.line() as usize).unwrap_or(0);
        let get = |c: usize| record.get(col(c)).unwrap_or("");
        let nonempty = |c: usize| {
            let v = get(c);
            if v.is_empty() {
                Err(column_error(source, line, COLUMNS[c], col(c), "must not be empty".into()))
            } else {
                Ok(v.to_string())
            }
        };
        let condition = |c: usize| {
            let v = get(c);
            Condition::parse(v).ok_or_else(|| {
                column_error(
                    source,
                    line,
                    COLUMNS[c],
                    col(c),
                    format!(
                        "expected a condition {}, found {v:?}",
                        super::list_conditions(&Condition::EVERY, "or")
                    ),
                )
            })
        };
        let pilot = nonempty(0)?;
        let scenario = nonempty(1)?;
        let first = condition(2)?;
        let second = condition(3)?;
        if first == second {
            return Err(column_error(
                source,
                line,
                COLUMNS[3],
                col(3),
                format!("the second condition is the first one ({first})"),
            ));
        }
        let verdict = Verdict::parse(get(4)).ok_or_else(|| {
            column_error(
                source,
                line,
                COLUMNS[4],
                col(4),
                format!("expected first, second or tie, found {:?}", get(4)),
            )
        })?;
        let timestamp = index[5].map(|k| record.get(k).unwrap_or("").to_string()).filter(|t| !t.is_empty());
        rows.push(ResultRow {
            line,
            pilot,
            scenario,
            first,
            second,
            verdict,
            timestamp,
        });
    }
    Ok(rows)
}

/// The CSV text of rows (with the header), as [`run_plan`](super::run_plan) writes them.
pub fn to_csv(rows: &[ResultRow], header: bool) -> String {
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    if header {
        w.write_record(COLUMNS).expect("writing to memory");
    }
    for r in rows {
        w.write_record(r.fields()).expect("writing to memory");
    }
    String::from_utf8(w.into_inner().expect("writing to memory")).expect("UTF-8 fields")
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "pilot,scenario,first,second,verdict,timestamp\n\
                        1,large-roll,N,F,second,2026-01-01T00:00:00Z\n\
                        1,large-roll,Omega,C,tie,\n";

    #[test]
    fn reads_rows_by_column_name() {
        let rows = parse_results("r.csv", GOOD).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].winner(), Some(Condition::F));
        assert_eq!(rows[1].winner(), None);
        assert_eq!(rows[1].line, 3);
        let reordered = "verdict,first,second,scenario,pilot,extra\nfirst,C,N,wind,2,x\n";
        let rows = parse_results("r.csv", reordered).unwrap();
        assert_eq!(rows[0].first, Condition::C);
        assert_eq!(rows[0].pilot, "2");
        assert_eq!(rows[0].timestamp, None);
        let rows = parse_results("r.csv", "pilot,scenario,first,second,verdict\n1,wind,MPC,C,first\n").unwrap();
        assert_eq!((rows[0].first, rows[0].winner()), (Condition::Mpc, Some(Condition::Mpc)));
        assert_eq!(to_csv(&rows, false), "1,wind,MPC,C,first,\n");
    }

    #[test]
    fn round_trips() {
        let rows = parse_results("r.csv", GOOD).unwrap();
        let text = to_csv(&rows, true);
        let mut again = parse_results("r.csv", &text).unwrap();
        for (a, b) in again.iter_mut().zip(&rows) {
            a.line = b.line;
        }
        assert_eq!(again, rows);
    }

    #[test]
    fn malformed_rows_name_line_and_column() {
        let bad = GOOD.replace("Omega,C,tie", "Omega,C,frist");
        let e = parse_results("r.csv", &bad).unwrap_err().to_string();
        assert_eq!(e, "r.csv:3: verdict (column 5): expected first, second or tie, found \"frist\"");
        let bad = GOOD.replace("N,F,second", "N,X,second");
        let e = parse_results("r.csv", &bad).unwrap_err();
        assert_eq!((e.line, e.field.as_deref()), (Some(2), Some("second (column 4)")));
        let bad = GOOD.replace("N,F,second", "N,N,second");
        assert_eq!(parse_results("r.csv", &bad).unwrap_err().line, Some(2));
        let bad = format!("{GOOD}1,large-roll,N,C\n");
        let e = parse_results("r.csv", &bad).unwrap_err();
        assert_eq!(e.line, Some(4), "{e}");
        let e = parse_results("r.csv", "pilot,scenario,first,verdict\n").unwrap_err();
        assert!(e.to_string().contains("missing column `second`"), "{e}");
    }
}

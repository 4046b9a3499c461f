//! `hexcue tune`: choose the parameters of a base tuning for a set of scenarios, against what the
//! pilot's vestibular system perceives (docs/tuning.md).
//!
//! The optimiser is CMA-ES (the `cmaes` crate, seeded, so a seed gives one result) in the unit
//! cube of the base's search space ([`space`]). Every candidate is a TOML text parsed by the normal
//! loader ([`tuning_file`]) and run through the daemon's per-tick function on every training
//! scenario ([`evaluate`]); validation scenarios are run only for the base and the result.
//!
//! Scale: the candidates of a generation are evaluated on every core (rayon); a batch engine runs
//! independent restarts as shards (`--shard I/N` or its environment, [`shard`]), each with the seed
//! `--seed` + I, and `tune merge` keeps the best. Each run keeps a journal of its evaluations, so a
//! killed run replays the optimiser's path from it without evaluating again.

pub mod evaluate;
pub mod shard;
pub mod space;
pub mod tuning_file;

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde_json::{json, Value};

use crate::algo::platform::geometry::Geometry;
use crate::commands::fidelity::{self, Channel, Region};
use crate::commands::plots::{self, Panel, Series, PALETTE};
use crate::config::tuning::Tuning;
use crate::config::Config;
use crate::error::{io_error, Error, InputError};
use evaluate::{mean_objective, Measures, PreparedScenario};
use shard::{Fingerprint, Shard};
use space::SearchSpace;
use tuning_file::BaseTuning;

/// Bumped when the objective or the search space changes meaning, so that a journal or a result
/// of an older definition is not taken for this one's.
const OBJECTIVE_VERSION: &str = "objective-1";
/// The optimiser's initial step, in the unit cube: a quarter of every key's range.
const INITIAL_STEP: f64 = 0.25;
/// Per squared unit-cube distance outside the bounds (the candidate is evaluated at the nearest
/// point inside): keeps the search distribution from drifting out (Hansen's boundary handling).
const OUTSIDE_PENALTY: f64 = 100.0;
/// Per fidelity level a `--region` target is missed by.
const REGION_PENALTY: f64 = 10.0;
/// A candidate the loader refuses (a bound would have to be wrong): worse than any run.
const REFUSED_CANDIDATE: f64 = 1e6;
/// The name of the optimiser in reports.
const OPTIMISER: &str = "CMA-ES (the cmaes crate 0.2, default population 4 + 3 ln n, negative weights)";

/// `hexcue tune`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    pub merge: Option<MergeCommand>,
    #[command(flatten)]
    pub run: RunArgs,
}

/// `hexcue tune merge`.
#[derive(clap::Subcommand, Debug)]
pub enum MergeCommand {
    /// Combine the shards of a tune (independent restarts): keep the best, report the spread.
    Merge(MergeArgs),
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Where the merged tuning.toml and result.json go.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Shard results: a shard's folder (with result.json), or a folder holding shard-I-of-N/.
    #[arg(value_name = "SHARD_DIR", required = true)]
    pub shards: Vec<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The tuning to start from: a name in the tuning directory or a file. Its algorithm chooses
    /// the search space (docs/tuning.md).
    #[arg(long, value_name = "NAME_OR_FILE", required = true)]
    pub base: Option<String>,
    /// A training scenario (repeatable): the optimiser sees these.
    #[arg(long = "scenario", value_name = "CSV", required = true)]
    pub scenarios: Vec<PathBuf>,
    /// A validation scenario (repeatable): never seen by the optimiser, reported for the base and
    /// the result.
    #[arg(long = "validate", value_name = "CSV")]
    pub validate: Vec<PathBuf>,
    /// Output directory: tuning.toml, result.json, report.md, convergence.csv and .png (a shard's
    /// go in DIR/shard-I-of-N/).
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// The optimiser's seed; shard I runs seed + I.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Objective evaluations the optimiser may spend (it finishes the generation it is in).
    #[arg(long, value_name = "N", default_value_t = 600)]
    pub evaluations: usize,
    /// This shard of independent restarts, I/N (default: from SLURM_ARRAY_TASK_ID and
    /// SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX and HEXCUE_SHARD_COUNT, else 0/1).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// A fidelity region a channel's baseline filters should reach, CHANNEL=low|medium|high
    /// (repeatable; channels: roll pitch yaw surge sway heave).
    #[arg(long = "region", value_name = "CHANNEL=REGION")]
    pub regions: Vec<String>,
    #[command(flatten)]
    pub config: crate::commands::ConfigArg,
}

pub fn main(a: &Args) -> Result<(), Error> {
    if let Some(MergeCommand::Merge(m)) = &a.merge {
        let merged = merge(&m.shards, &m.out)?;
        crate::commands::say_json(&merged);
        return Ok(());
    }
    let r = &a.run;
    let missing = |flag: &str| InputError::new("command line", "is required").field(flag);
    let base = r.base.as_deref().ok_or_else(|| missing("--base"))?;
    let out = r.out.as_deref().ok_or_else(|| missing("--out"))?;
    crate::commands::args::output_dir(out, "--out")?;
    if r.evaluations == 0 {
        return Err(InputError::new("command line", "must be at least 1").field("--evaluations").into());
    }
    let config_path = r.config.path()?;
    let config = Config::load(&config_path)?;
    let shard = Shard::resolve(r.shard.as_deref())?;
    let job = Job::new(
        &config,
        &config_path,
        base,
        &r.scenarios,
        &r.validate,
        &r.regions,
        r.seed,
        r.evaluations,
    )?;
    let dir = if shard.count == 1 {
        out.to_path_buf()
    } else {
        out.join(shard.label())
    };
    let started = Instant::now();
    let (result, reused) = job.run(shard, &dir)?;
    let mut said = json!({
        "dir": dir.display().to_string(),
        "shard": format!("{}/{}", shard.index, shard.count),
        "seed": result["seed"],
        "objective": result["objective"],
        "validation": result["validation"],
        "limit_flag_ticks_tuned": result["limit_flag_ticks"]["tuned"],
        "already_done": reused,
        "wall_time_s": started.elapsed().as_secs_f64(),
    });
    if let Some(j) = result.get("journal") {
        said["journal"] = j.clone();
    }
    crate::commands::say_json(&said);
    Ok(())
}

/// A fidelity target: this channel's baseline filters in at least this region.
pub type RegionTarget = (Channel, Region);

fn parse_region(text: &str) -> Result<RegionTarget, InputError> {
    let bad = || InputError::new("command line", format!("expected CHANNEL=low|medium|high, found \"{text}\"")).field("--region");
    let (c, r) = text.split_once('=').ok_or_else(bad)?;
    let channel = Channel::ALL.into_iter().find(|ch| ch.name() == c.trim()).ok_or_else(bad)?;
    let region = match r.trim() {
        "low" => Region::Low,
        "medium" => Region::Medium,
        "high" => Region::High,
        _ => return Err(bad()),
    };
    Ok((channel, region))
}

fn region_rank(r: Region) -> i32 {
    match r {
        Region::Low => 0,
        Region::Medium => 1,
        Region::High => 2,
    }
}

/// Everything one tune needs, loaded and checked before the first evaluation.
pub struct Job {
    pub config: Config,
    pub geometry: Geometry,
    pub base: BaseTuning,
    pub space: SearchSpace,
    pub training: Vec<PreparedScenario>,
    pub validation: Vec<PreparedScenario>,
    pub regions: Vec<RegionTarget>,
    pub seed: u64,
    pub evaluations: usize,
    /// Of the inputs alone (base, scenarios, config, geometry, budget, targets), without the seed:
    /// shards of one job share it.
    pub job_fingerprint: String,
}

/// One scenario's measures for the base and the tuned tuning.
struct Compared {
    name: String,
    base: Measures,
    tuned: Measures,
}

impl Job {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        config: &Config,
        config_path: &Path,
        base: &str,
        training: &[PathBuf],
        validation: &[PathBuf],
        regions: &[String],
        seed: u64,
        evaluations: usize,
    ) -> Result<Job, Error> {
        if training.is_empty() {
            return Err(InputError::new("command line", "at least one training scenario is needed")
                .field("--scenario")
                .into());
        }
        let geometry = crate::config::geometry::load(&config.geometry)?;
        let base = BaseTuning::load(base, &config.tuning_dir)?;
        let space = space::for_base(&base.table, base.tuning.algorithm);
        if space.dimensions.is_empty() {
            return Err(InputError::new(
                base.path.display().to_string(),
                format!("a \"{}\" tuning has nothing to tune", base.tuning.algorithm.as_str()),
            )
            .field("algorithm")
            .into());
        }
        let dt = config.dt_s();
        let load = |paths: &[PathBuf]| -> Result<Vec<PreparedScenario>, Error> {
            paths.iter().map(|p| Ok(PreparedScenario::load(p, dt)?)).collect()
        };
        let regions = regions.iter().map(|r| parse_region(r)).collect::<Result<Vec<_>, _>>()?;
        let mut f = Fingerprint::default();
        f.add(OBJECTIVE_VERSION.as_bytes()).add(env!("CARGO_PKG_VERSION").as_bytes());
        f.add(base.text.as_bytes());
        f.add_file(config_path)?.add_file(&config.geometry)?;
        for p in training {
            f.add(b"training").add_file(p)?;
        }
        for p in validation {
            f.add(b"validation").add_file(p)?;
        }
        f.add(&evaluations.to_le_bytes());
        for r in regions.iter() {
            f.add(format!("{}={}", r.0.name(), r.1.as_str()).as_bytes());
        }
        Ok(Job {
            config: config.clone(),
            geometry,
            space,
            training: load(training)?,
            validation: load(validation)?,
            base,
            regions,
            seed,
            evaluations,
            job_fingerprint: f.hex(),
        })
    }

    /// The values of the search keys at unit-cube point `u`.
    fn values_at(&self, u: &[f64]) -> Vec<(String, f64)> {
        self.space
            .dimensions
            .iter()
            .zip(u)
            .map(|(d, &x)| (d.key.clone(), d.decode(x)))
            .collect()
    }

    /// The base's point in the unit cube (its values clamped into the bounds).
    fn base_point(&self) -> Vec<f64> {
        self.space
            .dimensions
            .iter()
            .map(|d| {
                let (section, key) = d.key.split_once('.').expect("SECTION.KEY");
                d.encode(space::base_value(&self.base.table, section, key).unwrap_or(d.lo))
            })
            .collect()
    }

    /// How far `tuning`'s baseline filters miss the `--region` targets, in levels times the
    /// penalty.
    fn region_penalty(&self, tuning: &Tuning) -> f64 {
        if self.regions.is_empty() {
            return 0.0;
        }
        let report = fidelity::evaluate(tuning);
        self.regions
            .iter()
            .map(|&(c, want)| (region_rank(want) - region_rank(report.region(c))).max(0) as f64 * REGION_PENALTY)
            .sum()
    }

    /// Every training scenario through `tuning`, in parallel.
    fn measure(&self, tuning: &Tuning, scenarios: &[PreparedScenario]) -> Vec<Measures> {
        scenarios
            .par_iter()
            .map(|s| evaluate::evaluate(tuning, &self.config, &self.geometry, s))
            .collect()
    }

    /// The objective of `tuning` on `scenarios` (the mean over them, and the region penalty).
    pub fn objective(&self, tuning: &Tuning, scenarios: &[PreparedScenario]) -> f64 {
        mean_objective(&self.measure(tuning, scenarios)) + self.region_penalty(tuning)
    }

    /// The optimiser's objective at `x` (unit cube, possibly outside it).
    fn objective_at(&self, x: &[f64]) -> f64 {
        let inside: Vec<f64> = x.iter().map(|v| v.clamp(0.0, 1.0)).collect();
        let outside: f64 = x.iter().zip(&inside).map(|(a, b)| (a - b) * (a - b)).sum();
        let text = tuning_file::tuning_text(&self.base.table, &self.values_at(&inside), "candidate");
        match tuning_file::parse_candidate(&text) {
            Ok(t) => self.objective(&t, &self.training) + OUTSIDE_PENALTY * outside,
            Err(_) => REFUSED_CANDIDATE,
        }
    }

    /// Run the optimiser for `shard` into `dir`; the result document, and whether it was found
    /// already done.
    pub fn run(&self, shard: Shard, dir: &Path) -> Result<(Value, bool), Error> {
        std::fs::create_dir_all(dir).map_err(|e| io_error(dir, e))?;
        let seed = self.seed.wrapping_add(shard.index as u64);
        let mut run_fingerprint = Fingerprint::default();
        run_fingerprint.add(self.job_fingerprint.as_bytes()).add(&seed.to_le_bytes());
        let fingerprint = run_fingerprint.hex();
        let result_path = dir.join("result.json");
        if let Some(done) = crate::commands::read_json(&result_path).filter(|r| r["fingerprint"] == fingerprint.as_str()) {
            if dir.join("tuning.toml").is_file() {
                return Ok((done, true));
            }
        }
        let journal = Journal::open(&dir.join("evaluations.journal"), &fingerprint)?;
        let replayed_before = journal.known();

        // The optimiser.
        let start = self.base_point();
        let objective = |x: &cmaes::DVector<f64>| -> f64 {
            let point: Vec<f64> = x.iter().copied().collect();
            journal.value(&point, || self.objective_at(&point))
        };
        let mut cmaes = cmaes::CMAESOptions::new(start.clone(), INITIAL_STEP)
            .seed(seed)
            .max_function_evals(self.evaluations)
            .build(objective)
            .map_err(|e| Error::runtime(format!("the optimiser refused its options: {e:?}")))?;
        let start_value = journal.value(&start, || self.objective_at(&start));
        let mut best = (start.clone(), start_value);
        let mut convergence =
            vec![json!({"generation": 0, "evaluations": 1, "best": start_value, "generation_best": start_value, "sigma": INITIAL_STEP})];
        let termination = loop {
            let done = cmaes.next_parallel();
            if let Some(current) = cmaes.current_best_individual() {
                if current.value < best.1 {
                    best = (current.point.iter().copied().collect(), current.value);
                }
                convergence.push(json!({
                    "generation": cmaes.generation(),
                    "evaluations": cmaes.function_evals() + 1,
                    "best": best.1,
                    "generation_best": current.value,
                    "sigma": cmaes.sigma(),
                }));
            }
            if let Some(data) = done {
                break data.reasons.iter().map(|r| format!("{r:?}")).collect::<Vec<_>>();
            }
        };
        let evaluations = cmaes.function_evals() + 1;
        drop(cmaes);
        let journal_stats = json!({"replayed": replayed_before, "evaluated": journal.evaluated()});

        // The result, measured on both sets, written and reported.
        let inside: Vec<f64> = best.0.iter().map(|v| v.clamp(0.0, 1.0)).collect();
        let values = self.values_at(&inside);
        let base_name = self.base.tuning.name.clone();
        let probe = tuning_file::parse_candidate(&tuning_file::tuning_text(&self.base.table, &values, "probe"))?;
        let training = self.compare(&probe, &self.training);
        let validation = self.compare(&probe, &self.validation);
        let mean = |c: &[Compared], tuned: bool| -> f64 {
            mean_objective(&c.iter().map(|c| if tuned { c.tuned } else { c.base }).collect::<Vec<_>>())
        };
        let base_penalty = self.region_penalty(&self.base.tuning);
        let tuned_penalty = self.region_penalty(&probe);
        let objective_base = mean(&training, false) + base_penalty;
        let objective_tuned = mean(&training, true) + tuned_penalty;
        let validation_json = if validation.is_empty() {
            Value::Null
        } else {
            json!({"base": mean(&validation, false) + base_penalty, "tuned": mean(&validation, true) + tuned_penalty})
        };
        let date = tuning_file::provenance_date();
        let description = format!(
            "Tuned by hexcue tune from {base_name} (seed {seed}, {evaluations} evaluations, {date}): objective {objective_base:.4} -> {objective_tuned:.4} on {} training scenario(s){}",
            training.len(),
            match &validation_json {
                Value::Null => String::new(),
                v => format!(", {:.4} -> {:.4} on {} validation scenario(s)", v["base"].as_f64().unwrap_or(0.0), v["tuned"].as_f64().unwrap_or(0.0), validation.len()),
            }
        );
        let mut text = format!(
            "# Tuned by `hexcue tune` (docs/tuning.md) on {date}.\n# base: {base_name} ({}), seed {seed}, {evaluations} evaluations, fingerprint {fingerprint}\n# training: {}\n# validation: {}\n",
            self.base.path.display(),
            self.training.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
            if self.validation.is_empty() { "none".to_string() } else { self.validation.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ") },
        );
        text += &tuning_file::tuning_text(&self.base.table, &values, &description);
        tuning_file::write_validated(&dir.join("tuning.toml"), &text)?;

        let moved = self.moved(&values);
        let flagged = |c: &[Compared], tuned: bool| -> u64 {
            c.iter()
                .map(|c| if tuned { c.tuned.limit_flag_ticks } else { c.base.limit_flag_ticks })
                .sum()
        };
        let result = json!({
            "base": base_name,
            "base_file": self.base.path.display().to_string(),
            "algorithm": self.base.tuning.algorithm.as_str(),
            "seed": seed,
            "shard": {"index": shard.index, "count": shard.count},
            "evaluations": evaluations,
            "evaluation_budget": self.evaluations,
            "objective": {"base": objective_base, "tuned": objective_tuned},
            "validation": validation_json,
            "parameters": values.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
            "limit_flag_ticks": {"base": flagged(&training, false) + flagged(&validation, false), "tuned": flagged(&training, true) + flagged(&validation, true)},
            "moved": moved,
            "left_out": self.space.left_out.iter().map(|(k, why)| json!({"key": k, "why": why})).collect::<Vec<_>>(),
            "search_space": self.space.dimensions.iter().map(|d| json!({"key": d.key, "lo": d.lo, "hi": d.hi, "scale": d.scale.as_str()})).collect::<Vec<_>>(),
            "region_targets": self.regions.iter().map(|(c, r)| (c.name().to_string(), json!(r.as_str()))).collect::<serde_json::Map<_, _>>(),
            "region_penalty": {"base": base_penalty, "tuned": tuned_penalty},
            "scenarios": {"training": compared_json(&training), "validation": compared_json(&validation)},
            "convergence": convergence,
            "termination": termination,
            "optimiser": OPTIMISER,
            "date": date,
            "fingerprint": fingerprint,
            "job_fingerprint": self.job_fingerprint,
        });
        write_report(dir, &result)?;
        let text = serde_json::to_string_pretty(&result).map_err(|e| Error::runtime(e.to_string()))? + "\n";
        tuning_file::write_atomic(&result_path, text.as_bytes())?;
        let mut said = result;
        said["journal"] = journal_stats;
        Ok((said, false))
    }

    fn compare(&self, tuned: &Tuning, scenarios: &[PreparedScenario]) -> Vec<Compared> {
        let base = self.measure(&self.base.tuning, scenarios);
        let after = self.measure(tuned, scenarios);
        scenarios
            .iter()
            .zip(base.into_iter().zip(after))
            .map(|(s, (base, tuned))| Compared {
                name: s.name.clone(),
                base,
                tuned,
            })
            .collect()
    }

    /// The keys, base and tuned values, largest move (in the unit cube) first.
    fn moved(&self, values: &[(String, f64)]) -> Vec<Value> {
        let start = self.base_point();
        let mut rows: Vec<(f64, Value)> = self
            .space
            .dimensions
            .iter()
            .zip(values)
            .zip(start)
            .map(|((d, (_, tuned)), u0)| {
                let (section, key) = d.key.split_once('.').expect("SECTION.KEY");
                let base = space::base_value(&self.base.table, section, key);
                let shift = d.encode(*tuned) - u0;
                (
                    shift.abs(),
                    json!({"key": d.key, "base": base, "tuned": tuned, "shift_of_range": shift, "scale": d.scale.as_str()}),
                )
            })
            .collect();
        rows.sort_by(|a, b| b.0.total_cmp(&a.0));
        rows.into_iter().map(|(_, v)| v).collect()
    }
}

fn compared_json(c: &[Compared]) -> Vec<Value> {
    c.iter()
        .map(|c| json!({"scenario": c.name, "base": c.base.to_json(), "tuned": c.tuned.to_json()}))
        .collect()
}

/// The evaluations of one run, on disk: the optimiser is deterministic for its seed, so a rerun
/// after a kill asks for the same points in the same order and finds their values here.
struct Journal {
    known: Mutex<HashMap<Vec<u64>, f64>>,
    file: Mutex<std::fs::File>,
    replayed: usize,
    evaluated: std::sync::atomic::AtomicUsize,
}

impl Journal {
    fn open(path: &Path, fingerprint: &str) -> Result<Journal, Error> {
        let header = format!("# hexcue tune journal {fingerprint}\n");
        let mut known = HashMap::new();
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let reuse = text.starts_with(&header);
        if reuse {
            let (lines, _) = shard::complete_lines(&text);
            for line in lines.iter().skip(1) {
                if let Some((point, value)) = parse_journal_line(line) {
                    known.insert(point, value);
                }
            }
        }
        let replayed = known.len();
        // Keep the complete lines (a half-written last one is dropped), or start afresh for
        // another job's journal.
        let mut keep = if reuse {
            text[..shard::complete_lines(&text).1].to_string()
        } else {
            header
        };
        if keep.is_empty() {
            keep = format!("# hexcue tune journal {fingerprint}\n");
        }
        std::fs::write(path, &keep).map_err(|e| io_error(path, e))?;
        let file = std::fs::OpenOptions::new().append(true).open(path).map_err(|e| io_error(path, e))?;
        Ok(Journal {
            known: Mutex::new(known),
            file: Mutex::new(file),
            replayed,
            evaluated: Default::default(),
        })
    }

    fn known(&self) -> usize {
        self.replayed
    }

    fn evaluated(&self) -> usize {
        self.evaluated.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The value at `point`: from the journal, or computed and appended to it.
    fn value(&self, point: &[f64], compute: impl FnOnce() -> f64) -> f64 {
        let key: Vec<u64> = point.iter().map(|v| v.to_bits()).collect();
        if let Some(v) = self.known.lock().expect("journal lock").get(&key) {
            return *v;
        }
        let v = compute();
        self.evaluated.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let line = format!(
            "{} {:016x}\n",
            key.iter().map(|b| format!("{b:016x}")).collect::<Vec<_>>().join(","),
            v.to_bits()
        );
        // One write of a whole line: a kill leaves at most that line half-written.
        let _ = self.file.lock().expect("journal lock").write_all(line.as_bytes());
        self.known.lock().expect("journal lock").insert(key, v);
        v
    }
}

fn parse_journal_line(line: &str) -> Option<(Vec<u64>, f64)> {
    let (point, value) = line.split_once(' ')?;
    let point = point
        .split(',')
        .map(|h| u64::from_str_radix(h, 16).ok())
        .collect::<Option<Vec<_>>>()?;
    Some((point, f64::from_bits(u64::from_str_radix(value.trim(), 16).ok()?)))
}

/// `DIR/report.md` (before and after per scenario, the parameters that moved, convergence),
/// `DIR/convergence.csv` and `DIR/convergence.png`.
fn write_report(dir: &Path, r: &Value) -> Result<(), Error> {
    let num = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.4}"));
    let mut md = format!(
        "# hexcue tune: {} (seed {})\n\n{} evaluations of {}. Objective (docs/tuning.md, lower is better): **{} -> {}** on the training scenarios",
        r["base"].as_str().unwrap_or(""),
        r["seed"],
        r["evaluations"],
        r["optimiser"].as_str().unwrap_or(""),
        num(&r["objective"]["base"]),
        num(&r["objective"]["tuned"]),
    );
    if r["validation"].is_null() {
        md += "; no validation scenario was given.\n\n";
    } else {
        md += &format!(
            ", **{} -> {}** on the validation scenarios (never seen by the optimiser).\n\n",
            num(&r["validation"]["base"]),
            num(&r["validation"]["tuned"])
        );
    }
    md += "## Per scenario\n\n| set | scenario | objective base | tuned | perceived error base | tuned | clamped ticks base | tuned | tilt-saturated ticks base | tuned | false cue s base | tuned |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for set in ["training", "validation"] {
        for s in r["scenarios"][set].as_array().into_iter().flatten() {
            let (b, t) = (&s["base"], &s["tuned"]);
            md += &format!(
                "| {set} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                s["scenario"].as_str().unwrap_or(""),
                num(&b["objective"]),
                num(&t["objective"]),
                num(&b["vestibular_error"]),
                num(&t["vestibular_error"]),
                b["limit_flag_ticks"],
                t["limit_flag_ticks"],
                b["tilt_rate_saturated_ticks"],
                t["tilt_rate_saturated_ticks"],
                num(&b["false_cue_s"]),
                num(&t["false_cue_s"]),
            );
        }
    }
    md += "\n## Parameters, largest move first\n\n| key | base | tuned | shift (fraction of its range) | scale |\n|---|---|---|---|---|\n";
    for m in r["moved"].as_array().into_iter().flatten() {
        md += &format!(
            "| {} | {} | {} | {:+.3} | {} |\n",
            m["key"].as_str().unwrap_or(""),
            m["base"],
            m["tuned"],
            m["shift_of_range"].as_f64().unwrap_or(0.0),
            m["scale"].as_str().unwrap_or("")
        );
    }
    if let Some(left) = r["left_out"].as_array().filter(|l| !l.is_empty()) {
        md += "\nLeft out of the search: ";
        md += &left
            .iter()
            .map(|l| format!("{} ({})", l["key"].as_str().unwrap_or(""), l["why"].as_str().unwrap_or("")))
            .collect::<Vec<_>>()
            .join("; ");
        md += ".\n";
    }
    md += "\n## Convergence\n\nBest objective so far against evaluations: `convergence.csv`, `convergence.png`. Stopped by: ";
    md += &r["termination"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect::<Vec<_>>()
        .join(", ");
    md += ".\n";
    let path = dir.join("report.md");
    std::fs::write(&path, md).map_err(|e| io_error(&path, e))?;

    let mut csv = String::from("generation,evaluations,best,generation_best,sigma\n");
    let mut best = Vec::new();
    let mut generation = Vec::new();
    for c in r["convergence"].as_array().into_iter().flatten() {
        csv += &format!(
            "{},{},{},{},{}\n",
            c["generation"], c["evaluations"], c["best"], c["generation_best"], c["sigma"]
        );
        let e = c["evaluations"].as_f64().unwrap_or(0.0);
        best.push((e, c["best"].as_f64().unwrap_or(f64::NAN)));
        generation.push((e, c["generation_best"].as_f64().unwrap_or(f64::NAN)));
    }
    let path = dir.join("convergence.csv");
    std::fs::write(&path, csv).map_err(|e| io_error(&path, e))?;
    plots::time_history(
        &dir.join("convergence.png"),
        &format!("hexcue tune: {} (seed {})", r["base"].as_str().unwrap_or(""), r["seed"]),
        "objective evaluations",
        &[Panel::new(
            "objective (lower is better)",
            vec![
                Series::new("best so far", PALETTE[0], best),
                Series::new("best of the generation", PALETTE[1], generation).dashed(),
            ],
        )],
    )
}

/// The shard results under `dirs`: each a shard's folder, or a folder of `shard-I-of-N/`.
fn shard_results(dirs: &[PathBuf]) -> Result<Vec<(PathBuf, Value)>, Error> {
    let mut found = Vec::new();
    for d in dirs {
        if let Some(r) = crate::commands::read_json(&d.join("result.json")) {
            found.push((d.clone(), r));
            continue;
        }
        let mut subdirs: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(|e| io_error(d, e))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.file_name().and_then(|n| n.to_str()).and_then(Shard::from_label).is_some())
            .collect();
        subdirs.sort();
        let before = found.len();
        for s in subdirs {
            if let Some(r) = crate::commands::read_json(&s.join("result.json")) {
                found.push((s, r));
            }
        }
        if found.len() == before {
            return Err(InputError::new(
                d.display().to_string(),
                "holds no tune result (result.json, or shard-I-of-N/result.json)",
            )
            .into());
        }
    }
    Ok(found)
}

fn spread(values: &[f64]) -> Value {
    if values.is_empty() {
        return Value::Null;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n).sqrt();
    let median = if v.len() % 2 == 1 {
        v[v.len() / 2]
    } else {
        0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
    };
    json!({"min": v[0], "median": median, "max": v[v.len() - 1], "mean": mean, "std": sd, "n": v.len()})
}

/// `hexcue tune merge`: the best of the shards' restarts (lowest training objective; a tie goes
/// to the lower seed), with the spread of all of them.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Value, Error> {
    crate::commands::args::output_dir(out, "--out")?;
    let results = shard_results(dirs)?;
    let job = results[0].1["job_fingerprint"].clone();
    if let Some((d, _)) = results.iter().find(|(_, r)| r["job_fingerprint"] != job) {
        return Err(InputError::new(
            d.display().to_string(),
            "is a tune of other inputs (base, scenarios, config or budget) than the first shard",
        )
        .into());
    }
    let mut by_seed: Vec<&(PathBuf, Value)> = results.iter().collect();
    by_seed.sort_by_key(|(_, r)| r["seed"].as_u64().unwrap_or(u64::MAX));
    by_seed.dedup_by_key(|(_, r)| r["seed"].as_u64());
    let tuned = |r: &Value| r["objective"]["tuned"].as_f64().unwrap_or(f64::INFINITY);
    let (best_dir, best) = by_seed
        .iter()
        .min_by(|a, b| tuned(&a.1).total_cmp(&tuned(&b.1)))
        .map(|(d, r)| (d.clone(), r.clone()))
        .expect("at least one result");
    std::fs::create_dir_all(out).map_err(|e| io_error(out, e))?;
    let src = best_dir.join("tuning.toml");
    let text = std::fs::read_to_string(&src).map_err(|e| io_error(&src, e))?;
    tuning_file::write_validated(&out.join("tuning.toml"), &text)?;
    let expected = by_seed.iter().filter_map(|(_, r)| r["shard"]["count"].as_u64()).max().unwrap_or(1);
    let objectives: Vec<f64> = by_seed.iter().map(|(_, r)| tuned(r)).collect();
    let validations: Vec<f64> = by_seed.iter().filter_map(|(_, r)| r["validation"]["tuned"].as_f64()).collect();
    let mut merged = best.clone();
    merged["merged"] = json!({
        "best_from": best_dir.display().to_string(),
        "shards_found": by_seed.len(),
        "shards_expected": expected,
        "shards": by_seed.iter().map(|(d, r)| json!({"dir": d.display().to_string(), "seed": r["seed"], "objective_tuned": r["objective"]["tuned"], "validation_tuned": r["validation"]["tuned"]})).collect::<Vec<_>>(),
        "spread": {"objective_tuned": spread(&objectives), "validation_tuned": spread(&validations)},
    });
    if (by_seed.len() as u64) < expected {
        eprintln!(
            "hexcue tune merge: {} of {expected} shards found; the best of those is kept",
            by_seed.len()
        );
    }
    let text = serde_json::to_string_pretty(&merged).map_err(|e| Error::runtime(e.to_string()))? + "\n";
    tuning_file::write_atomic(&out.join("result.json"), text.as_bytes())?;
    Ok(json!({
        "dir": out.display().to_string(),
        "best_seed": merged["seed"],
        "objective": merged["objective"],
        "validation": merged["validation"],
        "merged": merged["merged"],
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_targets_name_a_channel_and_a_level() {
        assert_eq!(parse_region("roll=high").unwrap(), (Channel::Roll, Region::High));
        assert_eq!(parse_region(" surge = low ").unwrap(), (Channel::Surge, Region::Low));
        assert!(parse_region("roll").is_err());
        assert!(parse_region("elevator=high").is_err());
        assert!(parse_region("roll=best").is_err());
    }

    #[test]
    fn the_spread_of_the_restarts() {
        let s = spread(&[3.0, 1.0, 2.0, 10.0]);
        assert_eq!(s["min"], 1.0);
        assert_eq!(s["max"], 10.0);
        assert_eq!(s["median"], 2.5);
        assert_eq!(s["mean"], 4.0);
        assert_eq!(s["n"], 4);
        assert!(spread(&[]).is_null());
    }

    #[test]
    fn journal_lines_round_trip_the_exact_bits() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("j");
        let point = [0.1, 1.0 / 3.0, -0.0];
        {
            let j = Journal::open(&path, "abc").unwrap();
            assert_eq!(j.value(&point, || 42.125), 42.125);
            assert_eq!(j.value(&point, || unreachable!("known")), 42.125);
            assert_eq!(j.evaluated(), 1);
        }
        let j = Journal::open(&path, "abc").unwrap();
        assert_eq!(j.known(), 1);
        assert_eq!(j.value(&point, || unreachable!("from the file")), 42.125);
        // Another job's journal is not reused.
        let other = Journal::open(&path, "def").unwrap();
        assert_eq!(other.known(), 0);
    }
}

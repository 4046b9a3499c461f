//! Configuration files: the reader every file goes through ([`document`]), and the daemon's
//! config (`config/hexcue.toml`), checked once at start.

pub mod document;

use std::path::{Path, PathBuf};

use crate::constants::DEG;
use crate::error::InputError;
use document::{Document, TableReader};

/// The platform's single-degree-of-freedom capabilities (Table A.6), which normalise the cost
/// terms of the adaptive MDA (v_max, d_max, rate_max, angle_max of eqs. 6.9-6.43).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capabilities {
    pub surge_m: f64,
    pub sway_m: f64,
    pub heave_m: f64,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    pub surge_mps: f64,
    pub sway_mps: f64,
    pub heave_mps: f64,
    pub roll_radps: f64,
    pub pitch_radps: f64,
    pub yaw_radps: f64,
}

impl Capabilities {
    fn read(t: &TableReader<'_>) -> Result<Self, InputError> {
        let positive = |key: &str, scale: f64| -> Result<f64, InputError> {
            let v = t.f64(key)?;
            if v <= 0.0 {
                return Err(t.error_at(key, format!("must be greater than 0, found {v}")));
            }
            Ok(v * scale)
        };
        let c = Capabilities {
            surge_m: positive("surge_m", 1.0)?,
            sway_m: positive("sway_m", 1.0)?,
            heave_m: positive("heave_m", 1.0)?,
            roll_rad: positive("roll_deg", DEG)?,
            pitch_rad: positive("pitch_deg", DEG)?,
            yaw_rad: positive("yaw_deg", DEG)?,
            surge_mps: positive("surge_mps", 1.0)?,
            sway_mps: positive("sway_mps", 1.0)?,
            heave_mps: positive("heave_mps", 1.0)?,
            roll_radps: positive("roll_deg_s", DEG)?,
            pitch_radps: positive("pitch_deg_s", DEG)?,
            yaw_radps: positive("yaw_deg_s", DEG)?,
        };
        t.finish()?;
        Ok(c)
    }
}

/// Limits of the input validator: a sample beyond any of them is rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidationLimits {
    pub max_specific_force_mps2: f64,
    pub max_rate_radps: f64,
    pub min_alpha_rad: f64,
    pub max_alpha_rad: f64,
    pub max_flap_deg: f64,
}

/// The buffet generator's settings (Section 7.1.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuffetConfig {
    pub enabled: bool,
    pub seed: u64,
}

/// The real-time loop's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    pub rate_hz: f64,
    /// No new sample for longer than this and the MDA is fed the neutral aircraft.
    pub stale_limit_s: f64,
    /// Stale for longer than this and the platform parks.
    pub park_limit_s: f64,
    /// Duration of the engage and park moves.
    pub engage_time_s: f64,
    /// Duration of the blend between two tunings.
    pub transition_time_s: f64,
    pub lock_memory: bool,
    /// SCHED_FIFO priority of the loop thread; 0 leaves the default scheduler.
    pub realtime_priority: i32,
    /// CPUs the loop thread is pinned to; empty leaves it free.
    pub cpu_affinity: Vec<usize>,
    /// Publish a telemetry sample this often.
    pub telemetry_rate_hz: f64,
}

/// `config/hexcue.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub source: PathBuf,
    pub prefix: String,
    pub tuning_dir: PathBuf,
    pub geometry: PathBuf,
    pub default_tuning: String,
    pub capabilities: Capabilities,
    pub validation: ValidationLimits,
    pub buffet: BuffetConfig,
    pub loop_: LoopConfig,
}

/// The largest CPU number the loop can be pinned to (CPU_SETSIZE).
const MAX_CPUS: usize = 1024;

/// The default config path of the contract.
pub const DEFAULT_CONFIG: &str = "config/hexcue.toml";

impl Config {
    /// Load the config file; relative paths inside it are relative to the file's directory.
    pub fn load(path: &Path) -> Result<Config, InputError> {
        let doc = Document::read(path)?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_document(&doc, path, &base)
    }

    /// The default config, from the working directory or from the crate's own `config/`.
    pub fn load_default() -> Result<Config, InputError> {
        Self::load(&default_config_path())
    }

    fn from_document(doc: &Document, path: &Path, base: &Path) -> Result<Config, InputError> {
        let root = doc.root();
        let service = root.table("service")?;
        let prefix = service.str("prefix")?.to_string();
        if prefix.is_empty() || prefix.len() > 64 || !prefix.chars().all(|c| c.is_ascii_alphanumeric() || "-_./".contains(c)) {
            return Err(service.error_at("prefix", "must be 1 to 64 characters of letters, digits, - _ . /"));
        }
        service.finish()?;

        let paths = root.table("paths")?;
        let tuning_dir = base.join(paths.str("tuning_dir")?);
        let geometry = base.join(paths.str("geometry")?);
        let default_tuning = paths.str("default_tuning")?.to_string();
        paths.finish()?;

        let capabilities = Capabilities::read(&root.table("capabilities")?)?;

        let v = root.table("validation")?;
        let positive = |t: &TableReader<'_>, key: &str| -> Result<f64, InputError> {
            let x = t.f64(key)?;
            if x <= 0.0 {
                return Err(t.error_at(key, format!("must be greater than 0, found {x}")));
            }
            Ok(x)
        };
        let validation = ValidationLimits {
            max_specific_force_mps2: positive(&v, "max_specific_force_mps2")?,
            max_rate_radps: positive(&v, "max_rate_radps")?,
            min_alpha_rad: v.f64("min_alpha_deg")? * DEG,
            max_alpha_rad: v.f64("max_alpha_deg")? * DEG,
            max_flap_deg: positive(&v, "max_flap_deg")?,
        };
        if validation.min_alpha_rad >= validation.max_alpha_rad {
            return Err(v.error_at("max_alpha_deg", "must be greater than min_alpha_deg"));
        }
        v.finish()?;

        let b = root.table("buffet")?;
        let seed = b.i64_or("seed", 1)?;
        if seed < 0 {
            return Err(b.error_at("seed", "must not be negative"));
        }
        let buffet = BuffetConfig {
            enabled: b.bool_or("enabled", true)?,
            seed: seed as u64,
        };
        b.finish()?;

        let l = root.table("loop")?;
        let priority = l.i64_or("realtime_priority", 0)?;
        if !(0..=99).contains(&priority) {
            return Err(l.error_at("realtime_priority", format!("must be 0 (off) to 99, found {priority}")));
        }
        let mut cpus = Vec::new();
        if l.has("cpu_affinity") {
            for c in l.f64_array("cpu_affinity")? {
                if c.fract() != 0.0 || !(0.0..MAX_CPUS as f64).contains(&c) {
                    return Err(l.error_at(
                        "cpu_affinity",
                        format!("CPUs are whole numbers from 0 to {}, found {c}", MAX_CPUS - 1),
                    ));
                }
                cpus.push(c as usize);
            }
        }
        let loop_ = LoopConfig {
            rate_hz: positive(&l, "rate_hz")?,
            stale_limit_s: positive(&l, "stale_limit_s")?,
            park_limit_s: positive(&l, "park_limit_s")?,
            engage_time_s: l.f64("engage_time_s")?,
            transition_time_s: positive(&l, "transition_time_s")?,
            lock_memory: l.bool_or("lock_memory", true)?,
            realtime_priority: priority as i32,
            cpu_affinity: cpus,
            telemetry_rate_hz: positive(&l, "telemetry_rate_hz")?,
        };
        if !(1.0..=10_000.0).contains(&loop_.rate_hz) {
            return Err(l.error_at("rate_hz", format!("must be 1 to 10000 Hz, found {}", loop_.rate_hz)));
        }
        if loop_.telemetry_rate_hz > loop_.rate_hz {
            return Err(l.error_at("telemetry_rate_hz", "must not exceed rate_hz"));
        }
        for (key, v) in [
            ("stale_limit_s", loop_.stale_limit_s),
            ("park_limit_s", loop_.park_limit_s),
            ("engage_time_s", loop_.engage_time_s),
            ("transition_time_s", loop_.transition_time_s),
        ] {
            if v > 3600.0 {
                return Err(l.error_at(key, format!("must be at most 3600 s, found {v}")));
            }
        }
        if loop_.engage_time_s < 3.0 {
            return Err(l.error_at("engage_time_s", "engage and park take at least 3 s"));
        }
        if loop_.park_limit_s <= loop_.stale_limit_s {
            return Err(l.error_at("park_limit_s", "must be longer than stale_limit_s"));
        }
        l.finish()?;
        root.finish()?;
        Ok(Config {
            source: path.to_path_buf(),
            prefix,
            tuning_dir,
            geometry,
            default_tuning,
            capabilities,
            validation,
            buffet,
            loop_,
        })
    }
}

/// `config/hexcue.toml` in the working directory if there is one, else the crate's own.
pub fn default_config_path() -> PathBuf {
    let local = PathBuf::from(DEFAULT_CONFIG);
    if local.is_file() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_CONFIG)
    }
}

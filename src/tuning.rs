//! Tuning files: the parameter sets of Appendix A, one TOML file a tuning.
//!
//! Keys are the thesis's symbols in ASCII with the channel letter dropped, one table per channel
//! (see `docs/tunings.md` for every key and its default). Loading validates everything a filter
//! needs to be stable and every value a user can get wrong, and refuses with file, line and key.
//!
//! Relations of Appendix A.3: P20 = omega_hp, P50 = omega_hp_rot, P80 = omega_lp; k1 = 2 zeta_hp,
//! k3 = omega_hpb, k4 = 2 zeta_hp_rot, k6 = 2 zeta_lp, k8 = omega_lpb.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::config::document::{Document, TableReader};
use crate::constants::{TILT_ACCEL_LIMIT_RADPS2, TILT_RATE_LIMIT_RADPS};
use crate::error::InputError;

/// Which motion drive algorithm a tuning runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    /// The new UTIAS adaptive MDA of Chapter 6.
    Adaptive,
    /// The UTIAS classical MDA of Figure 3.1 (fixed parameters).
    Classical,
    /// The revised MDA with body-frame filters of Chapter 5 (Figure 5.1).
    BodyFrame,
    /// Case N: no motion (buffet only).
    None,
}

impl Algorithm {
    pub fn as_str(&self) -> &'static str {
        match self {
            Algorithm::Adaptive => "adaptive",
            Algorithm::Classical => "classical",
            Algorithm::BodyFrame => "body-frame",
            Algorithm::None => "none",
        }
    }
}

/// How the adaptive algorithm finds dJ/dP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gradient {
    /// The new algorithm: a one-step finite difference of the cost (eqs. 6.8, 6.25, 6.37, 6.42).
    Numerical,
    /// The original algorithm of Section 3.4: a sensitivity state under assumption 3.19
    /// (translational gains only).
    Analytical,
}

/// One adaptive parameter: its baseline P_i0, step size G_i and perturbation ΔP_i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveParam {
    pub baseline: f64,
    pub step: f64,
    pub delta: f64,
}

impl AdaptiveParam {
    pub fn adapts(&self) -> bool {
        self.step != 0.0
    }
}

/// Index of each adaptive parameter of a surge/pitch or sway/roll channel, in the thesis's
/// numbering (P1, P2, P4, P5, P7, P8).
pub const COUPLED_PARAM_INDEX: [usize; 6] = [1, 2, 4, 5, 7, 8];

/// Second-order (or first-order) rotational high-pass (eqs. 3.9-3.11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationalHp {
    pub order: u8,
    /// Damping ratio (unused for order 1).
    pub zeta: f64,
    pub omega: f64,
}

/// Third-order translational high-pass (eqs. 3.2-3.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TranslationalHp {
    pub zeta: f64,
    pub omega: f64,
    /// First-order break; 0 makes the filter second order.
    pub omega_b: f64,
}

/// The body-frame filters of a surge/pitch or sway/roll channel (Chapter 5, suffix `_b`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoupledBodyFilters {
    pub translational: TranslationalHp,
    pub rotational: RotationalHp,
}

/// Surge/pitch (subscript x) or sway/roll (subscript y).
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledTuning {
    pub kf: f64,
    pub kw: f64,
    pub zeta_hp: f64,
    pub omega_hpb: f64,
    pub zeta_lp: f64,
    pub omega_lpb: f64,
    pub tilt_rate_limit: f64,
    pub tilt_accel_limit: f64,
    pub rot_order: u8,
    pub zeta_hp_rot: f64,
    /// P1, P2, P4, P5, P7, P8; baselines P10, omega_hp, P40, omega_hp_rot, P70, omega_lp.
    pub params: [AdaptiveParam; 6],
    /// W0..W13 (W8 and W11 are not used by the thesis).
    pub weights: [f64; 14],
    pub body: Option<CoupledBodyFilters>,
}

impl CoupledTuning {
    pub fn omega_hp(&self) -> f64 {
        self.params[1].baseline
    }
    pub fn omega_hp_rot(&self) -> f64 {
        self.params[3].baseline
    }
    pub fn omega_lp(&self) -> f64 {
        self.params[5].baseline
    }
    pub fn tilt_enabled(&self) -> bool {
        self.omega_lp() > 0.0
    }
    pub fn baseline_translational(&self) -> TranslationalHp {
        TranslationalHp {
            zeta: self.zeta_hp,
            omega: self.omega_hp(),
            omega_b: self.omega_hpb,
        }
    }
    pub fn baseline_rotational(&self) -> RotationalHp {
        RotationalHp {
            order: self.rot_order,
            zeta: self.zeta_hp_rot,
            omega: self.omega_hp_rot(),
        }
    }
}

/// Heave (subscript z).
#[derive(Debug, Clone, PartialEq)]
pub struct HeaveTuning {
    pub kf: f64,
    pub zeta_hp: f64,
    pub omega_hpb: f64,
    /// Pz1, Pz2; baselines P10, omega_hp.
    pub params: [AdaptiveParam; 2],
    /// W0..W4.
    pub weights: [f64; 5],
    pub body: Option<TranslationalHp>,
}

impl HeaveTuning {
    pub fn baseline(&self) -> TranslationalHp {
        TranslationalHp {
            zeta: self.zeta_hp,
            omega: self.params[1].baseline,
            omega_b: self.omega_hpb,
        }
    }
}

/// Yaw (subscript ψ).
#[derive(Debug, Clone, PartialEq)]
pub struct YawTuning {
    pub kw: f64,
    pub order: u8,
    pub zeta_hp: f64,
    /// Pψ1, Pψ2; baselines P10, omega_hp.
    pub params: [AdaptiveParam; 2],
    /// W0..W4.
    pub weights: [f64; 5],
    pub body: Option<RotationalHp>,
}

impl YawTuning {
    pub fn baseline(&self) -> RotationalHp {
        RotationalHp {
            order: self.order,
            zeta: self.zeta_hp,
            omega: self.params[1].baseline,
        }
    }
}

/// A whole tuning. A channel whose table is absent does not move.
#[derive(Debug, Clone, PartialEq)]
pub struct Tuning {
    pub name: String,
    pub description: String,
    pub algorithm: Algorithm,
    pub gradient: Gradient,
    pub surge: Option<CoupledTuning>,
    pub sway: Option<CoupledTuning>,
    pub heave: Option<HeaveTuning>,
    pub yaw: Option<YawTuning>,
    /// The file it was read from.
    pub source: String,
}

/// The longest tuning name the wire can carry (`tuning` is 32 bytes, NUL-padded).
pub const MAX_NAME_BYTES: usize = 31;

impl Tuning {
    /// Load a tuning by name (a stem in `tuning_dir`) or by path, applying `--set` overrides.
    pub fn load(name_or_path: &str, tuning_dir: &Path, overrides: &[String]) -> Result<Tuning, InputError> {
        let path = resolve(name_or_path, tuning_dir)?;
        Self::load_file(&path, overrides)
    }

    /// Load one tuning file.
    pub fn load_file(path: &Path, overrides: &[String]) -> Result<Tuning, InputError> {
        let mut doc = Document::read(path)?;
        for o in overrides {
            doc.apply_override(o)?;
        }
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Self::from_document(&doc, &stem)
    }

    /// Parse a tuning from text (for tests and tools); `stem` stands for the file stem.
    pub fn parse(source: &str, text: &str, stem: &str) -> Result<Tuning, InputError> {
        let doc = Document::parse(source, text)?;
        Self::from_document(&doc, stem)
    }

    fn from_document(doc: &Document, stem: &str) -> Result<Tuning, InputError> {
        let root = doc.root();
        let name = root.opt_str("name")?.unwrap_or(stem).to_string();
        if !stem.is_empty() && name != stem {
            return Err(root.error_at(
                "name",
                format!("\"{name}\" differs from the file stem \"{stem}\", which names the tuning"),
            ));
        }
        if name.len() > MAX_NAME_BYTES || name.is_empty() {
            return Err(root.error_at("name", format!("must be 1 to {MAX_NAME_BYTES} bytes long")));
        }
        let description = root.opt_str("description")?.unwrap_or("").to_string();
        let algorithm = match root.str("algorithm")? {
            "adaptive" => Algorithm::Adaptive,
            "classical" => Algorithm::Classical,
            "body-frame" => Algorithm::BodyFrame,
            "none" => Algorithm::None,
            other => {
                return Err(root.error_at(
                    "algorithm",
                    format!("unknown algorithm \"{other}\"; expected adaptive, classical, body-frame or none"),
                ))
            }
        };
        let gradient = match root.opt_str("gradient")?.unwrap_or("numerical") {
            "numerical" => Gradient::Numerical,
            "analytical" => Gradient::Analytical,
            other => {
                return Err(root.error_at(
                    "gradient",
                    format!("unknown gradient \"{other}\"; expected numerical or analytical"),
                ))
            }
        };
        let ctx = Context { algorithm, gradient };
        let surge = root.opt_table("surge")?.map(|t| read_coupled(&t, &ctx)).transpose()?;
        let sway = root.opt_table("sway")?.map(|t| read_coupled(&t, &ctx)).transpose()?;
        let heave = root.opt_table("heave")?.map(|t| read_heave(&t, &ctx)).transpose()?;
        let yaw = root.opt_table("yaw")?.map(|t| read_yaw(&t, &ctx)).transpose()?;
        root.finish()?;
        Ok(Tuning {
            name,
            description,
            algorithm,
            gradient,
            surge,
            sway,
            heave,
            yaw,
            source: doc.source.clone(),
        })
    }

    /// k_f = diag(kfx, kfy, kfz) of eq. 3.1 (0 for a channel the tuning does not give).
    pub fn force_scales(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(
            self.surge.as_ref().map_or(0.0, |c| c.kf),
            self.sway.as_ref().map_or(0.0, |c| c.kf),
            self.heave.as_ref().map_or(0.0, |h| h.kf),
        )
    }

    /// k_ω = diag(kωp, kωq, kωr) of eq. 3.8, on the body axes x, y, z (roll, pitch, yaw).
    pub fn rate_scales(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(
            self.sway.as_ref().map_or(0.0, |c| c.kw),
            self.surge.as_ref().map_or(0.0, |c| c.kw),
            self.yaw.as_ref().map_or(0.0, |y| y.kw),
        )
    }

    /// Whether any parameter of this tuning adapts.
    pub fn adapts(&self) -> bool {
        self.algorithm == Algorithm::Adaptive
            && (self
                .surge
                .iter()
                .chain(self.sway.iter())
                .any(|c| c.params.iter().any(|p| p.adapts()))
                || self.heave.iter().any(|h| h.params.iter().any(|p| p.adapts()))
                || self.yaw.iter().any(|y| y.params.iter().any(|p| p.adapts())))
    }
}

/// Find a tuning file: a path to a file, or a stem in the tuning directory.
pub fn resolve(name_or_path: &str, tuning_dir: &Path) -> Result<PathBuf, InputError> {
    let as_path = Path::new(name_or_path);
    if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
        if as_path.is_file() {
            return Ok(as_path.to_path_buf());
        }
        return Err(InputError::new(name_or_path, "no such tuning file").field("--tuning"));
    }
    let candidate = tuning_dir.join(format!("{name_or_path}.toml"));
    if candidate.is_file() {
        return Ok(candidate);
    }
    let known = list_stems(tuning_dir).join(", ");
    Err(InputError::new(
        tuning_dir.display().to_string(),
        format!("no tuning named \"{name_or_path}\"; the directory holds: {known}"),
    )
    .field("--tuning"))
}

fn list_stems(dir: &Path) -> Vec<String> {
    let mut stems: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    stems.sort();
    stems
}

/// Load and validate every tuning of a directory; one bad file refuses the whole directory.
pub fn load_dir(dir: &Path) -> Result<BTreeMap<String, Tuning>, InputError> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| InputError::new(dir.display().to_string(), format!("cannot read the tuning directory: {e}")))?;
    let mut paths: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(InputError::new(
            dir.display().to_string(),
            "the tuning directory holds no .toml file",
        ));
    }
    let mut out = BTreeMap::new();
    for p in paths {
        let t = Tuning::load_file(&p, &[])?;
        out.insert(t.name.clone(), t);
    }
    Ok(out)
}

struct Context {
    algorithm: Algorithm,
    gradient: Gradient,
}

fn non_negative(t: &TableReader<'_>, key: &str, v: f64, what: &str) -> Result<f64, InputError> {
    if v < 0.0 {
        return Err(t.error_at(key, format!("{what} must not be negative, found {v}")));
    }
    Ok(v)
}

fn frequency(t: &TableReader<'_>, key: &str) -> Result<f64, InputError> {
    let v = t.f64(key)?;
    non_negative(t, key, v, "a frequency")
}

fn frequency_or(t: &TableReader<'_>, key: &str, default: f64) -> Result<f64, InputError> {
    let v = t.f64_or(key, default)?;
    non_negative(t, key, v, "a frequency")
}

fn damping(t: &TableReader<'_>, key: &str) -> Result<f64, InputError> {
    let v = t.f64(key)?;
    if v <= 0.0 {
        return Err(t.error_at(key, format!("a damping ratio must be greater than 0, found {v}")));
    }
    Ok(v)
}

fn scale(t: &TableReader<'_>, key: &str, default: Option<f64>) -> Result<f64, InputError> {
    let v = match default {
        Some(d) => t.f64_or(key, d)?,
        None => t.f64(key)?,
    };
    non_negative(t, key, v, "a scale factor")
}

fn order(t: &TableReader<'_>, key: &str) -> Result<u8, InputError> {
    match t.i64_or(key, 2)? {
        1 => Ok(1),
        2 => Ok(2),
        other => Err(t.error_at(key, format!("a filter order must be 1 or 2, found {other}"))),
    }
}

/// Read P_i0 (or its named baseline), G_i and ΔP_i; refuse a step size without its delta.
fn adaptive(t: &TableReader<'_>, i: usize, baseline: f64, ctx: &Context, analytical_ok: bool) -> Result<AdaptiveParam, InputError> {
    let g_key = format!("G{i}");
    let d_key = format!("dP{i}");
    let step = t.f64_or(&g_key, 0.0)?;
    non_negative(t, &g_key, step, "a step size")?;
    let delta = t.opt_f64(&d_key)?;
    if step != 0.0 {
        if ctx.algorithm != Algorithm::Adaptive {
            return Err(t.error_at(
                &g_key,
                format!("a step size needs algorithm = \"adaptive\", not \"{}\"", ctx.algorithm.as_str()),
            ));
        }
        if ctx.gradient == Gradient::Analytical && !analytical_ok {
            return Err(t.error_at(
                &g_key,
                "the analytical gradient of Section 3.4 is defined for the translational gains (G1) only",
            ));
        }
        match delta {
            None if ctx.gradient == Gradient::Numerical => {
                return Err(t.error_at(&g_key, format!("step size {g_key} = {step} is given without its delta {d_key}")))
            }
            Some(d) if d <= 0.0 => return Err(t.error_at(&d_key, format!("a perturbation must be greater than 0, found {d}"))),
            _ => {}
        }
    }
    Ok(AdaptiveParam {
        baseline,
        step,
        delta: delta.unwrap_or(0.0),
    })
}

fn weights<const N: usize>(t: &TableReader<'_>) -> Result<[f64; N], InputError> {
    let mut w = [0.0; N];
    for (i, wi) in w.iter_mut().enumerate() {
        let key = format!("W{i}");
        *wi = t.f64_or(&key, 0.0)?;
        non_negative(t, &key, *wi, "a weight")?;
    }
    Ok(w)
}

fn refuse_body_keys(t: &TableReader<'_>, ctx: &Context) -> Result<(), InputError> {
    if ctx.algorithm != Algorithm::BodyFrame {
        if let Some(k) = t.keys().into_iter().find(|k| k.ends_with("_b")) {
            return Err(t.error_at(k, "body-frame filter keys (suffix _b) need algorithm = \"body-frame\""));
        }
    }
    Ok(())
}

fn read_rotational(t: &TableReader<'_>, zeta_key: &str, omega_key: &str, order_key: &str) -> Result<RotationalHp, InputError> {
    let order = order(t, order_key)?;
    let omega = frequency(t, omega_key)?;
    let zeta = if order == 2 {
        damping(t, zeta_key)?
    } else {
        t.f64_or(zeta_key, 1.0)?
    };
    Ok(RotationalHp { order, zeta, omega })
}

fn read_translational(t: &TableReader<'_>, zeta_key: &str, omega_key: &str, omega_b_key: &str) -> Result<TranslationalHp, InputError> {
    Ok(TranslationalHp {
        zeta: damping(t, zeta_key)?,
        omega: frequency(t, omega_key)?,
        omega_b: frequency_or(t, omega_b_key, 0.0)?,
    })
}

fn read_coupled(t: &TableReader<'_>, ctx: &Context) -> Result<CoupledTuning, InputError> {
    refuse_body_keys(t, ctx)?;
    let kf = scale(t, "kf", None)?;
    let kw = scale(t, "kw", Some(0.0))?;
    let zeta_hp = damping(t, "zeta_hp")?;
    let omega_hp = frequency(t, "omega_hp")?;
    let omega_hpb = frequency_or(t, "omega_hpb", 0.0)?;

    let omega_lp = frequency_or(t, "omega_lp", 0.0)?;
    let (zeta_lp, omega_lpb) = if omega_lp > 0.0 {
        let z = damping(t, "zeta_lp")?;
        let b = frequency(t, "omega_lpb")?;
        if b <= 0.0 {
            return Err(t.error_at(
                "omega_lpb",
                "the first-order low-pass break must be greater than 0 when tilt coordination is on",
            ));
        }
        (z, b)
    } else {
        (t.f64_or("zeta_lp", 1.0)?, t.f64_or("omega_lpb", 100.0)?)
    };
    let tilt_rate_limit = t.f64_or("tilt_rate_limit", TILT_RATE_LIMIT_RADPS)?;
    let tilt_accel_limit = t.f64_or("tilt_accel_limit", TILT_ACCEL_LIMIT_RADPS2)?;
    for (k, v) in [("tilt_rate_limit", tilt_rate_limit), ("tilt_accel_limit", tilt_accel_limit)] {
        if v <= 0.0 {
            return Err(t.error_at(k, format!("a limit must be greater than 0, found {v}")));
        }
    }

    let (rot_order, zeta_hp_rot, omega_hp_rot) = if kw > 0.0 || t.has("omega_hp_rot") {
        let r = read_rotational(t, "zeta_hp_rot", "omega_hp_rot", "order_rot")?;
        (r.order, r.zeta, r.omega)
    } else {
        (order(t, "order_rot")?, t.f64_or("zeta_hp_rot", 1.0)?, 0.0)
    };

    let p10 = t.f64_or("P10", 1.0)?;
    let p40 = t.f64_or("P40", 1.0)?;
    let p70 = t.f64_or("P70", 1.0)?;
    let baselines = [p10, omega_hp, p40, omega_hp_rot, p70, omega_lp];
    let mut params = [AdaptiveParam {
        baseline: 0.0,
        step: 0.0,
        delta: 0.0,
    }; 6];
    for (slot, (&i, &b)) in params.iter_mut().zip(COUPLED_PARAM_INDEX.iter().zip(baselines.iter())) {
        *slot = adaptive(t, i, b, ctx, i == 1)?;
    }
    let weights = weights::<14>(t)?;

    let body = if ctx.algorithm == Algorithm::BodyFrame {
        Some(CoupledBodyFilters {
            translational: read_translational(t, "zeta_hp_b", "omega_hp_b", "omega_hpb_b")?,
            rotational: read_rotational(t, "zeta_hp_rot_b", "omega_hp_rot_b", "order_rot_b")?,
        })
    } else {
        None
    };
    t.finish()?;
    Ok(CoupledTuning {
        kf,
        kw,
        zeta_hp,
        omega_hpb,
        zeta_lp,
        omega_lpb,
        tilt_rate_limit,
        tilt_accel_limit,
        rot_order,
        zeta_hp_rot,
        params,
        weights,
        body,
    })
}

fn read_heave(t: &TableReader<'_>, ctx: &Context) -> Result<HeaveTuning, InputError> {
    refuse_body_keys(t, ctx)?;
    let kf = scale(t, "kf", None)?;
    let zeta_hp = damping(t, "zeta_hp")?;
    let omega_hp = frequency(t, "omega_hp")?;
    let omega_hpb = frequency_or(t, "omega_hpb", 0.0)?;
    let p10 = t.f64_or("P10", 1.0)?;
    let params = [adaptive(t, 1, p10, ctx, true)?, adaptive(t, 2, omega_hp, ctx, false)?];
    let weights = weights::<5>(t)?;
    let body = if ctx.algorithm == Algorithm::BodyFrame {
        Some(read_translational(t, "zeta_hp_b", "omega_hp_b", "omega_hpb_b")?)
    } else {
        None
    };
    t.finish()?;
    Ok(HeaveTuning {
        kf,
        zeta_hp,
        omega_hpb,
        params,
        weights,
        body,
    })
}

fn read_yaw(t: &TableReader<'_>, ctx: &Context) -> Result<YawTuning, InputError> {
    refuse_body_keys(t, ctx)?;
    let kw = scale(t, "kw", None)?;
    let rot = read_rotational(t, "zeta_hp", "omega_hp", "order")?;
    let p10 = t.f64_or("P10", 1.0)?;
    let params = [adaptive(t, 1, p10, ctx, false)?, adaptive(t, 2, rot.omega, ctx, false)?];
    let weights = weights::<5>(t)?;
    let body = if ctx.algorithm == Algorithm::BodyFrame {
        Some(read_rotational(t, "zeta_hp_b", "omega_hp_b", "order_b")?)
    } else {
        None
    };
    t.finish()?;
    Ok(YawTuning {
        kw,
        order: rot.order,
        zeta_hp: rot.zeta,
        params,
        weights,
        body,
    })
}

//! Model predictive motion cueing (MPC): each tick, a quadratic programme over a horizon of
//! move-blocked inputs, on the platform's pose dynamics and the pilot's vestibular model,
//! tracking what the pilot would perceive in the aircraft, inside the platform's limits, with a
//! washout to neutral (Dagdelen et al. 2009; the vestibular models of MATMPC, Chen, Bruschetta &
//! Beghi; docs/mpc.md has the formulation written out).
//!
//! - [`model`]: the linear model, its exact discretisation per block, the condensing;
//! - [`qp`]: the QP of one tick, its data, its solve by Clarabel and its optimality conditions;
//! - this file: the tuning, and [`MpcCore`], the loop's side: the state, the reference, what a
//!   solution or a miss makes of the tick.
//!
//! The loop's side allocates nothing; the solve does, and runs elsewhere (`chain::mpc`).

#![allow(clippy::needless_range_loop)] // index loops over matrix rows and columns read as the formulas do

pub mod model;
pub mod qp;

use nalgebra::{SVector, Vector3};

use crate::algo::frames::{EulerAngles, Pose};
use crate::algo::mda::{Capabilities, MdaOutput};
use crate::algo::platform::geometry::Geometry;
use crate::algo::vestibular::{Perceived, VestibularModel, VestibularParameters};
use model::{InputVector, LinearModel, StateVector, TickModel, NU, NX, NY};
pub use qp::{Kkt, Limits, MpcQp, Outcome, QpSolver, Request, Solution, MAX_BLOCKS, MAX_ROWS, MAX_VARS};

/// The MPC's parameters, from the `[mpc]` table of a tuning (docs/tunings.md, docs/mpc.md).
#[derive(Debug, Clone, PartialEq)]
pub struct MpcTuning {
    /// Block lengths of the move-blocking grid, in ticks, first to last.
    pub blocks: Vec<u32>,
    /// Time the loop waits for a solve, ms; also the solver's time limit. 0 forces the fallback
    /// on every tick (a test of the fallback).
    pub budget_ms: f64,
    /// The solver's iteration cap.
    pub max_iter: u32,
    /// The solver's gap and feasibility tolerance.
    pub tolerance: f64,
    /// Scale of the aircraft's perceived specific force (x, y, z) in the reference.
    pub kf: [f64; 3],
    /// Scale of the aircraft's perceived angular rate (roll, pitch, yaw) in the reference.
    pub kw: [f64; 3],
    /// Weights of the perceived specific-force error, (m/s²)⁻².
    pub w_force: [f64; 3],
    /// Weights of the perceived angular-rate error, (rad/s)⁻².
    pub w_rate: [f64; 3],
    /// Washout: weights of the pose (x, y, z, φ, θ, ψ).
    pub w_position: [f64; 6],
    /// Washout: weights of the pose rate.
    pub w_velocity: [f64; 6],
    /// Weights of the inputs (pose accelerations).
    pub w_input: [f64; 6],
    /// Fraction of the pose, pose-rate, leg speed and leg acceleration limits the QP may use.
    pub limit_fraction: f64,
    /// The usable leg range shrunk by this on both ends for the linearisation, m.
    pub leg_margin_m: f64,
}

impl Default for MpcTuning {
    fn default() -> Self {
        Self {
            blocks: vec![1, 3, 9, 27, 60, 90],
            budget_ms: 1.5,
            max_iter: 30,
            tolerance: 1e-6,
            kf: [0.6; 3],
            kw: [0.6; 3],
            w_force: [1.0, 1.0, 1.0],
            w_rate: [100.0, 100.0, 100.0],
            w_position: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            w_velocity: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5],
            w_input: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01],
            limit_fraction: 0.9,
            leg_margin_m: 0.01,
        }
    }
}

impl MpcTuning {
    pub fn horizon_ticks(&self) -> u32 {
        self.blocks.iter().sum()
    }
}

/// Where a tick's command came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Source {
    /// This tick's solve, in budget.
    #[default]
    Fresh,
    /// The previous tick's plan, one tick on (its solve was in budget and its first input ran).
    Shifted,
    /// The fallback MDA (this tick's solve missed its budget or failed).
    Fallback,
}

/// Counts since the last reset.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MpcStats {
    pub ticks: u64,
    pub fresh: u64,
    pub shifted: u64,
    pub fallbacks: u64,
    /// Solver time of the newest solution that arrived, s.
    pub last_solve_s: f64,
    pub max_solve_s: f64,
    pub last_iterations: u32,
}

/// Natural frequency of the offset that carries the MPC's last state into the fallback's output
/// and decays (critically damped), rad/s: the switch to the fallback is bumpless.
const OFFSET_OMEGA_RADPS: f64 = 2.0;

/// The loop's side of the MPC: plain data, copied without touching the heap.
#[derive(Debug, Clone)]
pub struct MpcCore {
    tick_model: TickModel,
    dt: f64,
    /// The model's state: the pose commanded, its rate, the cab's vestibular states.
    x: StateVector,
    /// The pilot's vestibular system in the aircraft: the reference.
    aircraft: VestibularModel,
    resting: Perceived,
    kf: [f64; 3],
    kw: [f64; 3],
    /// Ticks of the plan's first two blocks.
    first_blocks: [u32; 2],
    forced_miss: bool,
    seq: u64,
    plan: [f64; MAX_VARS],
    plan_seq: u64,
    source: Source,
    any_mpc_tick: bool,
    offset: [f64; 6],
    offset_rate: [f64; 6],
    previous_rates: [f64; 3],
    pub stats: MpcStats,
    last_request: Request,
    /// The model's resting state per unit of each pose axis ([`LinearModel::resting_state`]).
    resting_columns: [StateVector; 6],
}

impl MpcCore {
    /// The loop's side and the QP for the solver, for a tuning on a platform, at tick period `dt`.
    pub fn new(tuning: &MpcTuning, capabilities: &Capabilities, geometry: &Geometry, dt: f64) -> (Self, QpSolver) {
        let aircraft = VestibularModel::new(VestibularParameters::default(), dt).expect("the shipped vestibular parameters are valid");
        let otolith = std::array::from_fn(|a| aircraft.otolith_state_space(a).expect("three axes"));
        let canal = std::array::from_fn(|a| aircraft.canal_state_space(a).expect("three axes"));
        let model = LinearModel::new(&otolith, &canal);
        let lengths: Vec<f64> = tuning.blocks.iter().map(|&n| n as f64 * dt).collect();
        let limits = Limits::new(capabilities, geometry, tuning);
        let qp = MpcQp::new(&model, &lengths, tuning, limits, geometry);
        let solver = QpSolver::new(qp, tuning);
        let core = Self {
            tick_model: TickModel::new(&model, dt),
            dt,
            x: StateVector::zeros(),
            resting: aircraft.resting_response(),
            aircraft,
            kf: tuning.kf,
            kw: tuning.kw,
            first_blocks: [tuning.blocks[0], tuning.blocks.get(1).copied().unwrap_or(0)],
            forced_miss: tuning.budget_ms <= 0.0,
            seq: 0,
            plan: [0.0; MAX_VARS],
            plan_seq: u64::MAX,
            source: Source::Fallback,
            any_mpc_tick: false,
            offset: [0.0; 6],
            offset_rate: [0.0; 6],
            previous_rates: [0.0; 3],
            stats: MpcStats::default(),
            last_request: Request::default(),
            resting_columns: std::array::from_fn(|i| {
                let mut unit = [0.0; 6];
                unit[i] = 1.0;
                model.resting_state(&unit)
            }),
        };
        (core, solver)
    }

    /// Where the last tick's command came from.
    pub fn source(&self) -> Source {
        self.source
    }

    /// The budget is zero: every tick falls back.
    pub fn forced_miss(&self) -> bool {
        self.forced_miss
    }

    /// The request of the last tick.
    pub fn last_request(&self) -> &Request {
        &self.last_request
    }

    /// The commanded pose of the model's state.
    pub fn pose(&self) -> Pose {
        Pose::from_array(std::array::from_fn(|i| self.x[i]))
    }

    /// Start of a tick: the aircraft's perception steps, and the request for this tick's solve.
    #[inline]
    pub fn begin(&mut self, specific_force: &Vector3<f64>, body_rates: &Vector3<f64>) -> Request {
        let p = self.aircraft.step((*specific_force).into(), (*body_rates).into());
        self.seq += 1;
        let mut reference = [0.0; NY];
        for a in 0..3 {
            reference[a] = self.kf[a] * (p.specific_force_mps2[a] - self.resting.specific_force_mps2[a]);
            reference[3 + a] = self.kw[a] * p.angular_rate_radps[a];
        }
        self.last_request = Request {
            seq: self.seq,
            x0: std::array::from_fn(|i| self.x[i]),
            reference,
        };
        self.last_request
    }

    /// End of a tick: the command from this tick's solution (if it came in budget and solved),
    /// else the previous tick's plan one tick on (if that plan's first input ran last tick), else
    /// the fallback's output, carried bumplessly. Returns the command and whether it is the
    /// fallback's.
    #[inline]
    pub fn finish(&mut self, solution: Option<&Solution>, fallback: &MdaOutput) -> (MdaOutput, bool) {
        self.stats.ticks += 1;
        if let Some(s) = solution {
            self.stats.last_solve_s = s.solve_time_s;
            self.stats.max_solve_s = self.stats.max_solve_s.max(s.solve_time_s);
            self.stats.last_iterations = s.iterations;
        }
        let fresh = solution.filter(|s| !self.forced_miss && s.seq == self.seq && s.outcome == Outcome::Solved);
        let input = if let Some(s) = fresh {
            self.plan = s.u;
            self.plan_seq = s.seq;
            self.source = Source::Fresh;
            self.stats.fresh += 1;
            Some(InputVector::from_fn(|i, _| s.u[i]))
        } else if !self.forced_miss && self.source == Source::Fresh && self.plan_seq + 1 == self.seq {
            // One tick into the previous plan: its second block if the first was one tick long.
            let block = if self.first_blocks[0] > 1 || self.first_blocks[1] == 0 {
                0
            } else {
                1
            };
            self.source = Source::Shifted;
            self.stats.shifted += 1;
            Some(InputVector::from_fn(|i, _| self.plan[NU * block + i]))
        } else {
            None
        };
        if let Some(u) = input {
            self.any_mpc_tick = true;
            self.x = self.tick_model.step(&self.x, &u);
            return (self.output(&u), false);
        }
        (self.fall_back(fallback), true)
    }

    fn output(&self, u: &InputVector) -> MdaOutput {
        let x = &self.x;
        MdaOutput {
            pose: self.pose(),
            accel: Vector3::new(u[0], u[1], u[2]),
            velocity: Vector3::new(x[6], x[7], x[8]),
            euler_rates: EulerAngles::new(x[9], x[10], x[11]),
            tilt: [x[3], x[4]],
            tilt_rate: [x[9], x[10]],
        }
    }

    /// The fallback's output, plus an offset that starts at the MPC's state coasted one tick and
    /// decays (critically damped), so the switch moves no leg by a step; the model's state follows
    /// the command.
    fn fall_back(&mut self, mda: &MdaOutput) -> MdaOutput {
        let dt = self.dt;
        let w = OFFSET_OMEGA_RADPS;
        let target = mda.pose.to_array();
        let target_rate = [
            mda.velocity.x,
            mda.velocity.y,
            mda.velocity.z,
            mda.euler_rates.roll,
            mda.euler_rates.pitch,
            mda.euler_rates.yaw,
        ];
        let mut offset_accel = [0.0; 6];
        if self.source != Source::Fallback && self.any_mpc_tick {
            let coast = self.tick_model.step(&self.x, &InputVector::zeros());
            for i in 0..6 {
                self.offset[i] = coast[i] - target[i];
                self.offset_rate[i] = coast[6 + i] - target_rate[i];
            }
        } else {
            for i in 0..6 {
                offset_accel[i] = -2.0 * w * self.offset_rate[i] - w * w * self.offset[i];
                self.offset_rate[i] += dt * offset_accel[i];
                self.offset[i] += dt * self.offset_rate[i];
            }
        }
        self.source = Source::Fallback;
        self.stats.fallbacks += 1;
        let pose: [f64; 6] = std::array::from_fn(|i| target[i] + self.offset[i]);
        let rate: [f64; 6] = std::array::from_fn(|i| target_rate[i] + self.offset_rate[i]);
        let accel = Vector3::new(
            mda.accel.x + offset_accel[0],
            mda.accel.y + offset_accel[1],
            mda.accel.z + offset_accel[2],
        );
        // The model's state: the vestibular states driven by the command, pose and rate its own.
        let u = InputVector::from_fn(|i, _| {
            if i < 3 {
                accel[i]
            } else {
                (rate[i] - self.previous_rates[i - 3]) / dt
            }
        });
        let mut x = self.tick_model.step(&self.x, &u);
        for i in 0..6 {
            x[i] = pose[i];
            x[6 + i] = rate[i];
        }
        self.x = x;
        self.previous_rates = [rate[3], rate[4], rate[5]];
        MdaOutput {
            pose: Pose::from_array(pose),
            accel,
            velocity: Vector3::new(rate[0], rate[1], rate[2]),
            euler_rates: EulerAngles::new(rate[3], rate[4], rate[5]),
            tilt: mda.tilt,
            tilt_rate: mda.tilt_rate,
        }
    }

    /// Back to neutral, at rest.
    pub fn reset(&mut self) {
        self.aircraft.reset();
        self.x = StateVector::zeros();
        self.source = Source::Fallback;
        self.any_mpc_tick = false;
        self.plan_seq = u64::MAX;
        self.offset = [0.0; 6];
        self.offset_rate = [0.0; 6];
        self.previous_rates = [0.0; 3];
        self.stats = MpcStats::default();
    }

    /// Start from the flight as it is: the aircraft's perception at the steady state of (f, ω),
    /// the platform at rest at `pose` with its vestibular states at their rest there.
    pub fn settle(&mut self, specific_force: &Vector3<f64>, body_rates: &Vector3<f64>, pose: &Pose) {
        self.reset();
        self.aircraft.settle((*specific_force).into(), (*body_rates).into());
        // The resting state without allocating (settle runs on the loop when it engages): the
        // state is linear in the pose, its columns computed at construction.
        let p = pose.to_array();
        let mut x = StateVector::zeros();
        for (i, column) in self.resting_columns.iter().enumerate() {
            x += column * p[i];
        }
        self.x = x;
    }

    /// The perceived output the model predicts for its state (for tests and telemetry).
    pub fn perceived(&self) -> SVector<f64, NY> {
        self.tick_model.output(&self.x, &InputVector::zeros())
    }

    pub fn state(&self) -> &[f64] {
        &self.x.as_slice()[..NX]
    }
}

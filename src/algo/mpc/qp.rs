//! The condensed quadratic programme of one tick, and its solve by Clarabel.
//!
//! Decision variables: the block inputs U = (u_1, …, u_N), NU each. Cost
//! `½ Uᵀ H U + (Gx x0 + Gr r)ᵀ U` (the constant dropped), with
//! `H = Σ_j w_j (Ly_jᵀ Qy Ly_j + Su_jᵀ Qx Su_j + E_jᵀ R E_j)`, `Ly_j = C Su_j + D E_j`, w_j the
//! block's share of the horizon. Constraints `A U ≤ b` at the end of every block: pose and pose
//! rate inside a box, leg lengths and leg speeds inside their limits linearised about the present
//! pose (the leg Jacobian), leg accelerations J u_j inside theirs. The formulation is written out in
//! docs/mpc.md.
//!
//! What changes from tick to tick is q (the state and the reference), b (the state, the pose's leg
//! lengths) and the values of A (the Jacobian); P and the sparsity of A never change, so the
//! solver's symbolic factorisation is kept.

#![allow(clippy::needless_range_loop)] // index loops over matrix rows and columns read as the formulas do

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT};
use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

use super::model::{Condensed, LinearModel, StateVector, NU, NX, NY};
use super::MpcTuning;
use crate::algo::frames::Pose;
use crate::algo::platform::geometry::{Geometry, LEGS};
use crate::algo::platform::kinematics::{jacobian, leg_lengths};

/// Longest grid the fixed-size hand-over carries.
pub const MAX_BLOCKS: usize = 16;
/// Predicted pose and pose rate at the end of a block: lifted variables of the QP.
pub const LIFTED: usize = 12;
/// Decision variables at most: the block inputs and the lifted pose and rate of every block.
pub const MAX_VARS: usize = (NU + LIFTED) * MAX_BLOCKS;
/// Inequality rows per block: pose ±, pose rate ±, input ±, leg length ±.
pub const ROWS_PER_BLOCK: usize = 8 * 6;
/// Rows of the first block only: leg speed ± and leg acceleration ±.
pub const FIRST_BLOCK_ROWS: usize = 4 * 6;
/// Constraint rows at most: the lifting's equalities, then the inequalities.
pub const MAX_ROWS: usize = (LIFTED + ROWS_PER_BLOCK) * MAX_BLOCKS + FIRST_BLOCK_ROWS;

/// What the loop hands the solver: the tick, the model's state and the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    pub seq: u64,
    pub x0: [f64; NX],
    pub reference: [f64; NY],
}

impl Default for Request {
    fn default() -> Self {
        Self {
            seq: 0,
            x0: [0.0; NX],
            reference: [0.0; NY],
        }
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Outcome {
    /// Solved to the tolerance.
    Solved,
    /// The iteration cap was reached.
    MaxIterations,
    /// The time budget was reached.
    MaxTime,
    /// Infeasible (the present state violates a limit no input can restore in time) or
    /// numerically stuck.
    #[default]
    Failed,
}

/// What the solver hands back: the tick it solved, the block inputs and the duals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    pub seq: u64,
    pub outcome: Outcome,
    pub iterations: u32,
    pub solve_time_s: f64,
    pub u: [f64; MAX_VARS],
    pub z: [f64; MAX_ROWS],
}

impl Default for Solution {
    fn default() -> Self {
        Self {
            seq: 0,
            outcome: Outcome::Failed,
            iterations: 0,
            solve_time_s: 0.0,
            u: [0.0; MAX_VARS],
            z: [0.0; MAX_ROWS],
        }
    }
}

/// The limits the constraints use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub pose: [f64; 6],
    pub rate: [f64; 6],
    pub leg_lo_m: f64,
    pub leg_hi_m: f64,
    pub leg_speed_mps: f64,
    pub leg_accel_mps2: f64,
    /// Bound on each input: the leg acceleration limit over the largest leg acceleration a unit
    /// input of that axis can cause (1 for a translation, the platform's joint radius for a
    /// rotation), so that no single axis alone can exceed it.
    pub input: [f64; 6],
}

impl Limits {
    /// The platform's single-DOF excursions and speeds (Table A.6) and its legs, each scaled by
    /// `limit_fraction`; the usable leg range shrunk by `leg_margin_m` for the linearisation.
    pub fn new(capabilities: &crate::algo::mda::Capabilities, geometry: &Geometry, tuning: &MpcTuning) -> Self {
        let c = capabilities;
        let k = tuning.limit_fraction;
        let (lo, hi) = geometry.usable_range_m();
        let radius = geometry.platform_joints_m.iter().map(|p| p.norm()).fold(0.0, f64::max);
        let a = geometry.max_accel_mps2 * k;
        Self {
            input: [a, a, a, a / radius, a / radius, a / radius],
            pose: [c.surge_m, c.sway_m, c.heave_m, c.roll_rad, c.pitch_rad, c.yaw_rad].map(|v| v * k),
            rate: [c.surge_mps, c.sway_mps, c.heave_mps, c.roll_radps, c.pitch_radps, c.yaw_radps].map(|v| v * k),
            leg_lo_m: lo + tuning.leg_margin_m,
            leg_hi_m: hi - tuning.leg_margin_m,
            leg_speed_mps: geometry.max_speed_mps * k,
            leg_accel_mps2: geometry.max_accel_mps2 * k,
        }
    }
}

/// Residuals of the optimality (KKT) conditions of a solution, each relative to the size of the
/// terms it balances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kkt {
    /// ‖H U + q + Aᵀ z‖∞ / (1 + max(‖H U‖∞, ‖q‖∞, ‖Aᵀ z‖∞)).
    pub stationarity: f64,
    /// max(|A U − b| on the equalities, (A U − b)₊ on the inequalities) / (1 + ‖b‖∞).
    pub primal: f64,
    /// max(−z)₊ on the inequalities / (1 + ‖z‖∞).
    pub dual: f64,
    /// max_i |s_i z_i| / (1 + ‖q‖∞) over the inequalities.
    pub complementarity: f64,
}

/// The QP of one tick, condensed in the inputs, with the predicted pose and pose rate of each
/// block lifted as variables (bound to the inputs by equalities) so that every limit is a sparse
/// row: the KKT system stays sparse and its factorisation cheap.
#[derive(Debug, Clone)]
pub struct MpcQp {
    blocks: usize,
    condensed: Condensed,
    h: DMatrix<f64>,
    gx: DMatrix<f64>,
    gr: DMatrix<f64>,
    limits: Limits,
    geometry: Geometry,
    /// The structural non-zeros of A, column by column (row, column).
    pattern: Vec<(usize, usize)>,
    col_ptr: Vec<usize>,
    a: DMatrix<f64>,
    pub q: Vec<f64>,
    pub b: Vec<f64>,
    pub a_values: Vec<f64>,
}

/// Row offsets inside a block's inequalities.
const POSE: usize = 0;
const RATE: usize = 12;
const INPUT: usize = 24;
const LENGTH: usize = 36;
/// Offsets in the first block's rows, after every block's.
const SPEED: usize = 0;
const ACCEL: usize = 12;

impl MpcQp {
    pub fn new(model: &LinearModel, lengths_s: &[f64], tuning: &MpcTuning, limits: Limits, geometry: &Geometry) -> Self {
        let n = lengths_s.len();
        assert!(n > 0 && n <= MAX_BLOCKS, "1 to {MAX_BLOCKS} blocks");
        let nu = NU * n;
        let nv = (NU + LIFTED) * n;
        let condensed = Condensed::new(model, lengths_s);
        let horizon: f64 = lengths_s.iter().sum();
        let qy = DMatrix::from_diagonal(&DVector::from_iterator(
            NY,
            tuning.w_force.iter().chain(tuning.w_rate.iter()).copied(),
        ));
        let mut qx_diag = DVector::zeros(NX);
        for i in 0..6 {
            qx_diag[i] = tuning.w_position[i];
            qx_diag[6 + i] = tuning.w_velocity[i];
        }
        let qx = DMatrix::from_diagonal(&qx_diag);
        let r = DMatrix::from_diagonal(&DVector::from_column_slice(&tuning.w_input));
        let mut h = DMatrix::zeros(nv, nv);
        let mut gx = DMatrix::zeros(nv, NX);
        let mut gr = DMatrix::zeros(nv, NY);
        for j in 0..n {
            let w = lengths_s[j] / horizon;
            let su = &condensed.su[j];
            let sx = &condensed.sx[j];
            let mut ly = &model.c * su;
            let mut e = DMatrix::zeros(NU, nu);
            e.view_mut((0, NU * j), (NU, NU)).fill_with_identity();
            ly += &model.d * &e;
            let lyt_qy = ly.transpose() * &qy;
            let hj = (&lyt_qy * &ly + su.transpose() * &qx * su + e.transpose() * &r * &e) * w;
            let mut hv = h.view_mut((0, 0), (nu, nu));
            hv += hj;
            let mut gxv = gx.view_mut((0, 0), (nu, NX));
            gxv += (&lyt_qy * &model.c * sx + su.transpose() * &qx * sx) * w;
            let mut grv = gr.view_mut((0, 0), (nu, NY));
            grv -= lyt_qy * w;
        }
        // Symmetric to the last bit, so that the upper triangle is the whole matrix.
        let h = (&h + h.transpose()) * 0.5;
        let m = (LIFTED + ROWS_PER_BLOCK) * n + FIRST_BLOCK_ROWS;
        let mut qp = Self {
            blocks: n,
            condensed,
            h,
            gx,
            gr,
            limits,
            geometry: *geometry,
            pattern: Vec::new(),
            col_ptr: Vec::new(),
            a: DMatrix::zeros(m, nv),
            q: vec![0.0; nv],
            b: vec![0.0; m],
            a_values: Vec::new(),
        };
        // The structure: the constant rows, and every Jacobian entry as if non-zero.
        qp.fill_constant_rows();
        qp.fill_jacobian_rows(&Matrix6::from_element(1.0));
        for col in 0..nv {
            qp.col_ptr.push(qp.pattern.len());
            for row in 0..m {
                if qp.a[(row, col)] != 0.0 {
                    qp.pattern.push((row, col));
                }
            }
        }
        qp.col_ptr.push(qp.pattern.len());
        qp.a_values = vec![0.0; qp.pattern.len()];
        qp.update(&Request::default());
        qp
    }

    /// Decision variables: the block inputs, then each block's lifted pose and rate.
    pub fn variables(&self) -> usize {
        (NU + LIFTED) * self.blocks
    }

    /// Equality rows (the lifting), first.
    pub fn equalities(&self) -> usize {
        LIFTED * self.blocks
    }

    pub fn rows(&self) -> usize {
        (LIFTED + ROWS_PER_BLOCK) * self.blocks + FIRST_BLOCK_ROWS
    }

    fn lifted(&self, j: usize) -> usize {
        NU * self.blocks + LIFTED * j
    }

    fn inequality(&self, j: usize) -> usize {
        self.equalities() + ROWS_PER_BLOCK * j
    }

    fn first_rows(&self) -> usize {
        self.equalities() + ROWS_PER_BLOCK * self.blocks
    }

    /// The rows that never change: the lifting Y_j − Su_j U = Sx_j x0, the boxes.
    fn fill_constant_rows(&mut self) {
        let nu = NU * self.blocks;
        for j in 0..self.blocks {
            let (y, base) = (self.lifted(j), self.inequality(j));
            for r in 0..LIFTED {
                let row = LIFTED * j + r;
                self.a[(row, y + r)] = 1.0;
                for c in 0..nu {
                    self.a[(row, c)] = -self.condensed.su[j][(r, c)];
                }
            }
            for d in 0..6 {
                self.a[(base + POSE + d, y + d)] = 1.0;
                self.a[(base + POSE + 6 + d, y + d)] = -1.0;
                self.a[(base + RATE + d, y + 6 + d)] = 1.0;
                self.a[(base + RATE + 6 + d, y + 6 + d)] = -1.0;
                self.a[(base + INPUT + d, NU * j + d)] = 1.0;
                self.a[(base + INPUT + 6 + d, NU * j + d)] = -1.0;
            }
        }
    }

    /// The rows of the leg Jacobian: leg lengths of every block's pose, the first block's leg
    /// speeds and accelerations.
    fn fill_jacobian_rows(&mut self, jac: &Matrix6<f64>) {
        let first = self.first_rows();
        let y0 = self.lifted(0);
        for j in 0..self.blocks {
            let (y, base) = (self.lifted(j), self.inequality(j));
            for i in 0..LEGS {
                for k in 0..6 {
                    self.a[(base + LENGTH + i, y + k)] = jac[(i, k)];
                    self.a[(base + LENGTH + 6 + i, y + k)] = -jac[(i, k)];
                }
            }
        }
        for i in 0..LEGS {
            for k in 0..6 {
                self.a[(first + SPEED + i, y0 + 6 + k)] = jac[(i, k)];
                self.a[(first + SPEED + 6 + i, y0 + 6 + k)] = -jac[(i, k)];
                self.a[(first + ACCEL + i, k)] = jac[(i, k)];
                self.a[(first + ACCEL + 6 + i, k)] = -jac[(i, k)];
            }
        }
    }

    /// Build q, b and the values of A for a request.
    pub fn update(&mut self, request: &Request) {
        let x0 = StateVector::from_column_slice(&request.x0);
        let r = DVector::from_column_slice(&request.reference);
        let x0d = DVector::from_column_slice(&request.x0);
        let q = &self.gx * &x0d + &self.gr * &r;
        self.q.copy_from_slice(q.as_slice());
        let p0 = Pose::from_array(std::array::from_fn(|i| x0[i]));
        let p0v = Vector6::from_fn(|i, _| x0[i]);
        let jac: Matrix6<f64> = jacobian(&self.geometry, &p0);
        let l0 = leg_lengths(&self.geometry, &p0);
        let jp0 = jac * p0v;
        let lim = self.limits;
        self.fill_jacobian_rows(&jac);
        for j in 0..self.blocks {
            let base = self.inequality(j);
            let px = &self.condensed.sx[j] * &x0d;
            for r in 0..LIFTED {
                self.b[LIFTED * j + r] = px[r];
            }
            for d in 0..6 {
                self.b[base + POSE + d] = lim.pose[d];
                self.b[base + POSE + 6 + d] = lim.pose[d];
                self.b[base + RATE + d] = lim.rate[d];
                self.b[base + RATE + 6 + d] = lim.rate[d];
                self.b[base + INPUT + d] = lim.input[d];
                self.b[base + INPUT + 6 + d] = lim.input[d];
                // L0 + J (p − p0) ≤ hi and ≥ lo.
                self.b[base + LENGTH + d] = lim.leg_hi_m - l0[d] + jp0[d];
                self.b[base + LENGTH + 6 + d] = l0[d] - jp0[d] - lim.leg_lo_m;
            }
        }
        let first = self.first_rows();
        for d in 0..6 {
            self.b[first + SPEED + d] = lim.leg_speed_mps;
            self.b[first + SPEED + 6 + d] = lim.leg_speed_mps;
            self.b[first + ACCEL + d] = lim.leg_accel_mps2;
            self.b[first + ACCEL + 6 + d] = lim.leg_accel_mps2;
        }
        for (v, &(row, col)) in self.a_values.iter_mut().zip(&self.pattern) {
            *v = self.a[(row, col)];
        }
    }

    /// The first block's input of a solution.
    pub fn first_input(u: &[f64]) -> [f64; NU] {
        std::array::from_fn(|i| u[i])
    }

    /// P = H, upper triangle, every entry of the inputs' block stored (the lifted variables have
    /// no cost of their own).
    pub fn p_csc(&self) -> CscMatrix<f64> {
        let nv = self.variables();
        let nu = NU * self.blocks;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for c in 0..nv {
            if c < nu {
                for r in 0..=c {
                    rowval.push(r);
                    nzval.push(self.h[(r, c)]);
                }
            }
            colptr.push(rowval.len());
        }
        CscMatrix::new(nv, nv, colptr, rowval, nzval)
    }

    pub fn a_csc(&self) -> CscMatrix<f64> {
        let rowval = self.pattern.iter().map(|&(r, _)| r).collect();
        CscMatrix::new(self.rows(), self.variables(), self.col_ptr.clone(), rowval, self.a_values.clone())
    }

    /// The optimality conditions of (x, z) for the data last built by [`MpcQp::update`],
    /// computed here from the matrices, independently of the solver: stationarity
    /// H x + q + Aᵀ z = 0; primal feasibility, A x + s = b with s = 0 on the equalities and
    /// s ≥ 0 on the inequalities; dual feasibility z ≥ 0 on the inequalities; complementarity
    /// s_i z_i = 0.
    pub fn kkt(&self, x: &[f64], z: &[f64]) -> Kkt {
        let nv = self.variables();
        let m = self.rows();
        let me = self.equalities();
        let x = DVector::from_column_slice(&x[..nv]);
        let z = DVector::from_column_slice(&z[..m]);
        let q = DVector::from_column_slice(&self.q);
        let b = DVector::from_column_slice(&self.b);
        let hx = &self.h * &x;
        let atz = self.a.transpose() * &z;
        let grad = &hx + &q + &atz;
        let inf = |v: &DVector<f64>| v.amax();
        let s = &b - &self.a * &x;
        let primal = s
            .iter()
            .enumerate()
            .map(|(i, &v)| if i < me { v.abs() } else { (-v).max(0.0) })
            .fold(0.0, f64::max);
        let dual = z.iter().skip(me).map(|v| (-v).max(0.0)).fold(0.0, f64::max);
        let complementarity = s.iter().zip(z.iter()).skip(me).map(|(s, z)| (s * z).abs()).fold(0.0, f64::max);
        Kkt {
            stationarity: inf(&grad) / (1.0 + inf(&hx).max(inf(&q)).max(inf(&atz))),
            primal: primal / (1.0 + inf(&b)),
            dual: dual / (1.0 + inf(&z)),
            complementarity: complementarity / (1.0 + inf(&q)),
        }
    }
}

/// Clarabel over the tick's QP: set up once (symbolic and numeric factorisation), then each solve
/// only updates q, b and the values of A. Clarabel is an interior-point solver and cannot be
/// warm-started from a previous solution; what carries over is the factorisation's structure.
///
/// A solve allocates (Clarabel's timers): it runs on a thread of its own, never the loop's.
pub struct QpSolver {
    pub qp: MpcQp,
    solver: DefaultSolver<f64>,
}

impl std::fmt::Debug for QpSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QpSolver").field("variables", &self.qp.variables()).finish()
    }
}

impl QpSolver {
    pub fn new(qp: MpcQp, tuning: &MpcTuning) -> Self {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(tuning.max_iter)
            .tol_gap_abs(tuning.tolerance)
            .tol_gap_rel(tuning.tolerance)
            .tol_feas(tuning.tolerance)
            .presolve_enable(false)
            .iterative_refinement_enable(false)
            .equilibrate_enable(false)
            .build()
            .expect("the MPC's solver settings are valid");
        let cones: [SupportedConeT<f64>; 2] = [ZeroConeT(qp.equalities()), NonnegativeConeT(qp.rows() - qp.equalities())];
        let solver = DefaultSolver::new(&qp.p_csc(), &qp.q, &qp.a_csc(), &qp.b, &cones, settings).expect("the MPC's QP is well formed");
        Self { qp, solver }
    }

    /// Solve the QP of `request` into `out`; `out.solve_time_s` is the wall time of the whole
    /// (building the tick's data and the solve), on this thread's clock.
    pub fn solve(&mut self, request: &Request, out: &mut Solution) {
        let started = std::time::Instant::now();
        self.solve_untimed(request, out);
        out.solve_time_s = started.elapsed().as_secs_f64();
    }

    fn solve_untimed(&mut self, request: &Request, out: &mut Solution) {
        self.qp.update(request);
        let ok = self.solver.update_q(&self.qp.q).is_ok()
            && self.solver.update_b(&self.qp.b).is_ok()
            && self.solver.update_A(&self.qp.a_values).is_ok();
        out.seq = request.seq;
        if !ok {
            out.outcome = Outcome::Failed;
            return;
        }
        self.solver.solve();
        let s = &self.solver.solution;
        out.outcome = match s.status {
            SolverStatus::Solved => Outcome::Solved,
            SolverStatus::MaxIterations => Outcome::MaxIterations,
            SolverStatus::MaxTime => Outcome::MaxTime,
            _ => Outcome::Failed,
        };
        out.iterations = s.iterations;
        let nv = self.qp.variables();
        let m = self.qp.rows();
        out.u[..nv].copy_from_slice(&s.x[..nv]);
        out.z[..m].copy_from_slice(&s.z[..m]);
    }
}

//! The MPC in the chain: the loop's side ([`MpcCore`]) and the solver on a thread of its own,
//! joined by two lock-free single-slot hand-overs (triple buffers: the writer never waits, the
//! reader takes the newest), with the tuning's fallback MDA run beside it every tick.
//!
//! Why a thread: a Clarabel solve allocates (its timers, one allocation a solve, measured in
//! docs/mpc.md), and the tick path must not. The loop hands the solver the tick's state and
//! reference, wakes it (a futex wake, no lock), and waits for this tick's solution at most the
//! budget (in real time), or until it comes (offline: replay, tests, so the result does not depend
//! on the machine's load). A solution that does not come in time, or did not solve, gives the
//! previous plan one tick on or the fallback's output (status bit 64).
//!
//! A copy of an MPC motion (the loop's cache-warming shadow, the spare slot of the blend) is
//! detached from the solver: it never hands over a request, and falls back.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::Thread;
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use triple_buffer::{triple_buffer, Input, Output};

use crate::algo::frames::Pose;
use crate::algo::mda::{Capabilities, Mda, MdaOutput};
use crate::algo::mpc::{MpcCore, MpcTuning, QpSolver, Request, Solution};
use crate::algo::platform::geometry::Geometry;

/// How long the loop waits for a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveWait {
    /// At most the budget, on the wall clock (the daemon).
    Budget,
    /// Until the solve comes, whatever it takes (replay, bench, tests): the same flight gives the
    /// same commands on any machine.
    Complete,
}

/// How a solver thread sets itself up as it starts: a function that gives the calling thread a
/// SCHED_FIFO priority, and the priority. The daemon sets it (below its drivers' and bridges' and
/// above the flight model's: a solve the flight model or a build can preempt misses its budget,
/// and a solver that preempts a driver delays the commands on their way out); offline there is
/// none. A function, so that the chain does not depend on the runtime that provides it.
pub type SetPriority = fn(i32) -> Result<(), String>;

static SOLVER_SETUP: std::sync::Mutex<Option<(SetPriority, i32)>> = std::sync::Mutex::new(None);

/// Set how the solver threads of the MPC motions built from now on set themselves up (None: as
/// the thread that builds the motion).
pub fn set_solver_priority(setup: Option<(SetPriority, i32)>) {
    *SOLVER_SETUP.lock().unwrap_or_else(|e| e.into_inner()) = setup;
}

/// Offline, a solve that has not come in this long is taken as lost (the solver's thread died).
const COMPLETE_LIMIT: Duration = Duration::from_secs(10);

/// The loop's ends of the two hand-overs, and the solver's thread.
struct Link {
    requests: Input<Request>,
    solutions: Output<Solution>,
    stop: Arc<AtomicBool>,
    thread: Thread,
}

impl Drop for Link {
    /// The solver's thread ends when the link goes (off the loop: a retired motion is dropped by
    /// the control thread).
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        self.thread.unpark();
    }
}

/// An MPC motion: the loop's side, its link to the solver, and the fallback MDA.
pub struct MpcMotion {
    pub core: MpcCore,
    link: Option<Link>,
    pub wait: SolveWait,
    budget: Duration,
    /// The newest solution that came (for tests: its KKT conditions).
    pub last_solution: Solution,
    /// The last tick fell back.
    pub fell_back: bool,
    /// The solve time of a solution first seen on the last tick (its own or, late, an earlier
    /// tick's), s: what the telemetry's histogram counts, late solves included.
    pub new_solve_s: Option<f64>,
    seen_seq: u64,
}

impl Clone for MpcMotion {
    /// A detached copy: the same state, no solver.
    fn clone(&self) -> Self {
        Self {
            core: self.core.clone(),
            link: None,
            wait: self.wait,
            budget: self.budget,
            last_solution: self.last_solution,
            fell_back: self.fell_back,
            new_solve_s: None,
            seen_seq: self.seen_seq,
        }
    }
}

impl std::fmt::Debug for MpcMotion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcMotion")
            .field("attached", &self.link.is_some())
            .field("wait", &self.wait)
            .field("stats", &self.core.stats)
            .finish()
    }
}

impl MpcMotion {
    /// Build the QP and start the solver's thread (not on the loop: it allocates).
    pub fn new(tuning: &MpcTuning, capabilities: &Capabilities, geometry: &Geometry, dt: f64) -> Self {
        let (core, solver) = MpcCore::new(tuning, capabilities, geometry, dt);
        let (requests, request_out) = triple_buffer(&Request::default());
        let (solution_in, solutions) = triple_buffer(&Solution::default());
        let stop = Arc::new(AtomicBool::new(false));
        let handle = std::thread::Builder::new()
            .name("hexcue-mpc".into())
            .spawn({
                let stop = Arc::clone(&stop);
                move || solve_loop(solver, request_out, solution_in, stop)
            })
            .expect("the MPC's solver thread starts");
        // Detached: the thread ends on its own when the link's drop raises `stop`.
        let thread = handle.thread().clone();
        Self {
            core,
            link: Some(Link {
                requests,
                solutions,
                stop,
                thread,
            }),
            wait: SolveWait::Budget,
            budget: Duration::from_secs_f64(tuning.budget_ms.max(0.0) * 1e-3),
            last_solution: Solution::default(),
            fell_back: false,
            new_solve_s: None,
            seen_seq: 0,
        }
    }

    pub fn is_attached(&self) -> bool {
        self.link.is_some()
    }

    /// One tick: the fallback MDA always (so it is current when needed), the MPC's solve within
    /// the wait, and the command.
    #[inline]
    pub fn tick(&mut self, fallback: &mut Mda, f: &Vector3<f64>, w: &Vector3<f64>) -> MdaOutput {
        let mda = fallback.tick(f, w);
        let request = self.core.begin(f, w);
        self.new_solve_s = None;
        let got = match &mut self.link {
            Some(link) if !self.core.forced_miss() => {
                *link.requests.input_buffer_mut() = request;
                link.requests.publish();
                link.thread.unpark();
                let started = Instant::now();
                let limit = match self.wait {
                    SolveWait::Budget => self.budget,
                    SolveWait::Complete => COMPLETE_LIMIT,
                };
                let came = loop {
                    link.solutions.update();
                    let s = link.solutions.peek_output_buffer();
                    if s.seq == request.seq {
                        self.last_solution = *s;
                        break true;
                    }
                    if started.elapsed() >= limit {
                        break false;
                    }
                    std::hint::spin_loop();
                };
                let s = link.solutions.peek_output_buffer();
                if s.seq != 0 && s.seq != self.seen_seq {
                    self.seen_seq = s.seq;
                    self.new_solve_s = Some(s.solve_time_s);
                }
                came
            }
            _ => false,
        };
        let (out, fell_back) = self.core.finish(got.then_some(&self.last_solution), &mda);
        self.fell_back = fell_back;
        out
    }

    pub fn reset(&mut self) {
        self.core.reset();
        self.fell_back = false;
    }

    /// Start from the flight as it is, at the fallback's steady pose.
    pub fn settle(&mut self, f: &Vector3<f64>, w: &Vector3<f64>, steady: &MdaOutput) {
        self.core.settle(f, w, &steady.pose);
    }

    pub fn pose(&self) -> Pose {
        self.core.pose()
    }
}

/// The solver's thread: sleep until woken, solve the newest request, hand the solution over.
fn solve_loop(mut solver: QpSolver, mut requests: Output<Request>, mut solutions: Input<Solution>, stop: Arc<AtomicBool>) {
    let setup = *SOLVER_SETUP.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((set_priority, priority)) = setup.filter(|&(_, p)| p > 0) {
        if let Err(e) = set_priority(priority) {
            tracing::warn!("the MPC's solver: SCHED_FIFO {priority} refused ({e}); solving at normal priority");
        }
    }
    let mut last = u64::MAX;
    loop {
        if stop.load(Ordering::Acquire) {
            return;
        }
        requests.update();
        let r = *requests.peek_output_buffer();
        if r.seq != last && r.seq != 0 {
            last = r.seq;
            solver.solve(&r, solutions.input_buffer_mut());
            solutions.publish();
        } else {
            std::thread::park_timeout(Duration::from_millis(20));
        }
    }
}

//! `hexcue serve`: the real-time daemon.
//!
//! Five threads. The loop ([`rt_loop`]) owns the chain and ticks on absolute deadlines; it talks
//! to the others through atomics only ([`crate::runtime::handover`]) and makes no system call in a
//! tick but its sleep. The wire thread ([`wire`]) publishes what the loop hands over: it wakes on
//! its own timer just after each of the loop's deadlines (iceoryx2 0.10 allocates a small shared
//! state for every loaned sample, so publishing stays off the loop; waking the wire by a futex
//! would cost the loop a system call a tick). It also keeps the latency histograms and publishes
//! telemetry, and records every gap of more than 50 ms between two published commands with its
//! cause. The input thread ([`input`]) takes the flight model's newest sample from shared memory
//! just before each deadline and hands it to the loop, so that iceoryx2's connection handling
//! (which may wait for a peer that is still starting) never runs on the loop. The control thread serves `PREFIX/control`, builds new tunings off the loop and drops
//! retired ones. The main thread waits for signals and, with systemd, tells it READY and feeds its
//! watchdog while the loop ticks healthily.

pub mod control;
pub mod hooks;
pub mod input;
pub mod rt_loop;
pub mod wire;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use tracing::{info, warn};

use crate::algo::platform::geometry::Geometry;
use crate::chain::Motion;
use crate::config::tuning::{self, Tuning};
use crate::config::{Config, LoopConfig};
use crate::error::{Error, InputError};
use crate::runtime::handover::{Mailbox, Ring, SeqLock, Slot};
use crate::runtime::protocol::{ActuatorCommand, Telemetry};
use crate::runtime::rt;

pub use hooks::TestHooks;
pub use input::Input;
pub use rt_loop::{RtLoop, MAX_CATCH_UP_TICKS};
pub use wire::{GapCause, PublishGap, PublishGaps, Wire};

/// What the loop publishes about itself for the other threads.
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Snapshot {
    pub state: u32,
    pub status_flags: u32,
    pub tick_count: u64,
    pub overruns: u64,
    pub tuning: [u8; 32],
    pub next_tuning: [u8; 32],
    pub transition_progress: f64,
    pub last_tick_ns: u64,
}

/// When a tick ran: what the wire thread turns into the latency figures.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TickTiming {
    /// The tick's deadline and when the loop woke for it, CLOCK_MONOTONIC ns.
    pub deadline_ns: u64,
    pub woke_ns: u64,
    /// The compute time of the previous tick (wake to hand-over), ns; 0 for the first.
    pub previous_compute_ns: u64,
    /// An MPC solve time the tick first saw, ns (0: none, not an MPC tuning).
    pub mpc_solve_ns: u64,
}

/// One command handed to the wire, with the timing of the tick that made it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outgoing {
    pub command: ActuatorCommand,
    pub timing: TickTiming,
}

/// Everything the threads share; all of it lock-free.
#[derive(Debug)]
pub struct Shared {
    /// Commands and telemetry the loop has computed, for the wire thread to publish.
    pub commands: Ring<Outgoing>,
    pub telemetry: Ring<Telemetry>,
    /// The newest aircraft sample, from the input thread.
    pub input: SeqLock<input::Latest>,
    pub mailbox: Mailbox,
    /// A new tuning for the loop.
    pub incoming: Slot<Motion>,
    /// Motions the loop is done with, for the control thread to drop.
    pub retired: Slot<Motion>,
    pub snapshot: SeqLock<Snapshot>,
    pub shutdown: AtomicBool,
    /// The loop has left; the control thread may stop.
    pub loop_done: AtomicBool,
    /// CLOCK_MONOTONIC of the last tick that ran on time.
    pub healthy_ns: AtomicU64,
    /// The loop's next deadline, CLOCK_MONOTONIC ns (0 until it starts): the wire wakes after it.
    pub next_deadline_ns: AtomicU64,
    /// Commands the wire thread could not publish.
    pub publish_failures: AtomicU64,
}

impl Default for Shared {
    fn default() -> Self {
        Self {
            commands: Ring::new(256),
            telemetry: Ring::new(64),
            input: SeqLock::new(input::Latest::default()),
            mailbox: Mailbox::default(),
            incoming: Slot::default(),
            retired: Slot::default(),
            snapshot: SeqLock::new(Snapshot::default()),
            shutdown: AtomicBool::new(false),
            loop_done: AtomicBool::new(false),
            healthy_ns: AtomicU64::new(0),
            next_deadline_ns: AtomicU64::new(0),
            publish_failures: AtomicU64::new(0),
        }
    }
}

/// The daemon's options from the command line.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub prefix: String,
    pub auto_engage: bool,
    /// Write the daemon's figures here on exit: full latency histograms and every publish gap.
    pub report: Option<std::path::PathBuf>,
}

/// Load and check everything before any thread starts: a bad file is refused here (exit 2).
pub fn prepare(config: &Config) -> Result<(BTreeMap<String, Tuning>, Geometry), Error> {
    let tunings = tuning::load_dir(&config.tuning_dir)?;
    let geometry = crate::config::geometry::load(&config.geometry)?;
    if !tunings.contains_key(&config.default_tuning) {
        return Err(InputError::new(
            config.source.display().to_string(),
            format!("no tuning \"{}\" in {}", config.default_tuning, config.tuning_dir.display()),
        )
        .field("paths.default_tuning")
        .into());
    }
    Ok((tunings, geometry))
}

/// Run the daemon until SIGINT or SIGTERM has parked the platform.
pub fn serve(config: &Config, options: &ServeOptions) -> Result<(), Error> {
    let started_ns = rt::now_ns();
    crate::chain::mpc::set_solver_priority(Some((rt::set_realtime_priority, mpc_solver_priority(&config.loop_))));
    let (tunings, geometry) = prepare(config)?;
    let shared = Arc::new(Shared::default());
    {
        let shared = shared.clone();
        crate::runtime::signals::on_stop(move || shared.shutdown.store(true, Ordering::SeqCst))?;
    }
    let first = config.motion(&tunings[&config.default_tuning]);
    // Held open while the daemon runs: the kernel keeps the CPUs out of slow idle states.
    let _dma_latency =
        (config.loop_.cpu_dma_latency_us >= 0).then(|| match rt::hold_cpu_dma_latency(config.loop_.cpu_dma_latency_us as i32) {
            Ok(f) => Some(f),
            Err(e) => {
                warn!("{e}; idle states left to the kernel");
                None
            }
        });
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), Error>>();
    let wire_thread = {
        let (shared, prefix, ready_tx, config, report) = (
            shared.clone(),
            options.prefix.clone(),
            ready_tx.clone(),
            config.clone(),
            options.report.clone(),
        );
        std::thread::Builder::new()
            .name("hexcue-wire".into())
            .spawn(move || {
                apply_realtime(&config.loop_, false);
                wire::run(&prefix, &config, &shared, started_ns, report.as_deref(), ready_tx)
            })
            .map_err(|e| Error::runtime(format!("cannot start the wire thread: {e}")))?
    };
    let input_thread = {
        let (shared, prefix, ready_tx, loop_config) = (shared.clone(), options.prefix.clone(), ready_tx.clone(), config.loop_.clone());
        std::thread::Builder::new()
            .name("hexcue-input".into())
            .spawn(move || {
                apply_realtime(&loop_config, false);
                input::run(&prefix, &shared, ready_tx)
            })
            .map_err(|e| Error::runtime(format!("cannot start the input thread: {e}")))?
    };
    let rt_thread = {
        let (config, shared, options, ready_tx) = (config.clone(), shared.clone(), options.clone(), ready_tx.clone());
        std::thread::Builder::new()
            .name("hexcue-rt".into())
            .spawn(move || rt_loop::run(&config, &options, geometry, first, &shared, ready_tx))
            .map_err(|e| Error::runtime(format!("cannot start the loop thread: {e}")))?
    };
    let control_thread = {
        let (config, shared, prefix) = (config.clone(), shared.clone(), options.prefix.clone());
        std::thread::Builder::new()
            .name("hexcue-control".into())
            .spawn(move || control::serve_control(&config, &prefix, tunings, &shared, ready_tx))
            .map_err(|e| Error::runtime(format!("cannot start the control thread: {e}")))?
    };
    for _ in 0..4 {
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                shared.shutdown.store(true, Ordering::SeqCst);
                shared.loop_done.store(true, Ordering::SeqCst);
                let _ = rt_thread.join();
                let _ = wire_thread.join();
                let _ = input_thread.join();
                let _ = control_thread.join();
                return Err(e);
            }
            Err(_) => return Err(Error::runtime("a daemon thread died while starting")),
        }
    }
    info!(prefix = %options.prefix, tuning = %config.default_tuning, "hexcue serving");
    let notifier = crate::runtime::systemd::Notifier::from_env();
    notifier.ready();
    let period = config.period_ns();
    while !shared.loop_done.load(Ordering::SeqCst) {
        std::thread::sleep(std::time::Duration::from_millis(50));
        // Feed the watchdog only while the loop ticks on time.
        let last = shared.healthy_ns.load(Ordering::Acquire);
        if rt::now_ns().saturating_sub(last) < 20 * period {
            notifier.watchdog();
        }
    }
    notifier.stopping();
    let rt_result = rt_thread.join().map_err(|_| Error::runtime("the loop thread panicked"))?;
    let wire_result = wire_thread.join().map_err(|_| Error::runtime("the wire thread panicked"))?;
    let input_result = input_thread.join().map_err(|_| Error::runtime("the input thread panicked"))?;
    let control_result = control_thread.join().map_err(|_| Error::runtime("the control thread panicked"))?;
    rt_result?;
    wire_result?;
    input_result?;
    control_result?;
    info!("parked; exiting");
    Ok(())
}

/// The SCHED_FIFO priority of an MPC tuning's solver thread: below the drivers' and bridges'
/// (loop - 5), above the stand-in flight model's (loop - 10); 0 when the loop itself has none.
pub fn mpc_solver_priority(l: &LoopConfig) -> i32 {
    if l.realtime_priority > 0 {
        (l.realtime_priority - 8).max(1)
    } else {
        0
    }
}

/// Real-time settings for the calling thread: the loop's, and the wire thread's (which publishes
/// right after the loop computes, so it gets the same priority and CPUs). Memory locking is
/// process-wide and done once, by the loop.
pub(crate) fn apply_realtime(l: &LoopConfig, lock_memory: bool) {
    rt::go_realtime("daemon", l.realtime_priority, lock_memory && l.lock_memory);
    if !l.cpu_affinity.is_empty() {
        if let Err(e) = rt::set_affinity(&l.cpu_affinity) {
            warn!("CPU affinity {:?} refused ({e}); running unpinned", l.cpu_affinity);
        }
    }
}

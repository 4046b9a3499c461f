//! `hexcue serve`: the real-time daemon.
//!
//! Four threads. The loop ([`rt_loop`]) owns the pipeline and ticks at 180 Hz on absolute
//! deadlines; it talks to the others through atomics only ([`crate::handover`]). The wire thread
//! ([`Wire`]) publishes what the loop queues (iceoryx2 0.10 allocates a small shared state for
//! every loaned sample, so publishing stays off the loop, which wakes it with a futex unpark).
//! The control thread serves `PREFIX/control`, builds new tunings off the loop and drops retired
//! ones. The main thread waits for signals and, with systemd, tells it READY and feeds its
//! watchdog while the loop ticks healthily.

pub mod control;
pub mod core;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use tracing::{info, warn};

use crate::config::{Config, LoopConfig};
use crate::error::{Error, InputError};
use crate::handover::{Mailbox, Ring, SeqLock, Slot};
use crate::pipeline::Motion;
use crate::platform::geometry::Geometry;
use crate::protocol::{command, ActuatorCommand, AircraftState, Telemetry};
use crate::rt::{self, Histogram};
use crate::transport;
use crate::tuning::{self, Tuning};
use crate::validate::AircraftSample;
use core::{answer, CoreSettings, MotionCore};

/// What the loop publishes about itself for the other threads.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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

/// Everything the threads share; all of it lock-free.
#[derive(Debug)]
pub struct Shared {
    /// Commands and telemetry the loop has computed, for the wire thread to publish.
    pub commands: Ring<ActuatorCommand>,
    pub telemetry: Ring<Telemetry>,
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
    /// Commands the wire thread could not publish.
    pub publish_failures: AtomicU64,
}

impl Default for Shared {
    fn default() -> Self {
        Self {
            commands: Ring::new(256),
            telemetry: Ring::new(64),
            mailbox: Mailbox::default(),
            incoming: Slot::default(),
            retired: Slot::default(),
            snapshot: SeqLock::new(Snapshot::default()),
            shutdown: AtomicBool::new(false),
            loop_done: AtomicBool::new(false),
            healthy_ns: AtomicU64::new(0),
            publish_failures: AtomicU64::new(0),
        }
    }
}

/// The publishing side of the loop: the actuator and telemetry publishers, on their own thread.
pub struct Wire {
    actuators: iceoryx2::port::publisher::Publisher<transport::Ipc, ActuatorCommand, ()>,
    telemetry: iceoryx2::port::publisher::Publisher<transport::Ipc, Telemetry, ()>,
    _node: iceoryx2::node::Node<transport::Ipc>,
    /// Commands the publisher could not send (no free sample).
    pub failed: u64,
}

impl Wire {
    pub fn new(prefix: &str) -> Result<Wire, Error> {
        let node = transport::node("hexcue-wire")?;
        let actuators = transport::publisher(&transport::actuators(&node, prefix)?)?;
        let telemetry = transport::publisher(&transport::telemetry(&node, prefix)?)?;
        Ok(Wire {
            actuators,
            telemetry,
            _node: node,
            failed: 0,
        })
    }

    /// Publish everything queued, in order; how many commands went out.
    pub fn pump(&mut self, shared: &Shared) -> usize {
        let mut sent = 0;
        while let Some(c) = shared.commands.pop() {
            if transport::send(&self.actuators, c) {
                sent += 1;
            } else {
                self.failed += 1;
                shared.publish_failures.fetch_add(1, Ordering::Relaxed);
            }
        }
        while let Some(t) = shared.telemetry.pop() {
            transport::send(&self.telemetry, t);
        }
        sent
    }
}

/// The wire thread: publish whenever the loop wakes it, until the loop is done and all is out.
fn wire_loop(prefix: &str, shared: &Shared, ready: std::sync::mpsc::Sender<Result<(), Error>>) -> Result<(), Error> {
    let mut wire = match Wire::new(prefix) {
        Ok(w) => w,
        Err(e) => {
            let _ = ready.send(Err(Error::runtime(e.to_string())));
            return Err(e);
        }
    };
    let _ = ready.send(Ok(()));
    drop(ready);
    loop {
        std::thread::park_timeout(std::time::Duration::from_millis(20));
        wire.pump(shared);
        if shared.loop_done.load(Ordering::Acquire) {
            wire.pump(shared);
            break;
        }
    }
    if wire.failed > 0 {
        warn!("{} commands could not be published", wire.failed);
    }
    Ok(())
}

/// The daemon's options from the command line.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub prefix: String,
    pub auto_engage: bool,
}

/// Fault injection for the test suite and the soak harness, from the environment at start. Never
/// set in production: each one logs a warning.
///
/// - `HEXCUE_TEST_STALL_LOOP_AFTER_S=S`: after S seconds the loop stops ticking (it sleeps
///   forever), as a hung loop would; the systemd watchdog must then starve.
/// - `HEXCUE_TEST_DISABLE_LIMITER=1`: the limiter is bypassed, so a soak can show its verdict fails.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TestHooks {
    pub stall_loop_after_s: Option<f64>,
    pub disable_limiter: bool,
}

impl TestHooks {
    pub fn from_env() -> Self {
        let hooks = Self {
            stall_loop_after_s: std::env::var("HEXCUE_TEST_STALL_LOOP_AFTER_S").ok().and_then(|v| v.parse().ok()),
            disable_limiter: std::env::var("HEXCUE_TEST_DISABLE_LIMITER").is_ok_and(|v| v == "1"),
        };
        if let Some(s) = hooks.stall_loop_after_s {
            warn!("TEST HOOK: the loop will stall after {s} s");
        }
        if hooks.disable_limiter {
            warn!("TEST HOOK: the safety limiter is DISABLED");
        }
        hooks
    }
}

/// Load and check everything before any thread starts: a bad file is refused here (exit 2).
pub fn prepare(config: &Config) -> Result<(BTreeMap<String, Tuning>, Geometry), Error> {
    let tunings = tuning::load_dir(&config.tuning_dir)?;
    let geometry = Geometry::load(&config.geometry)?;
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
    let (tunings, geometry) = prepare(config)?;
    let shared = Arc::new(Shared::default());
    {
        let shared = shared.clone();
        ctrlc::set_handler(move || shared.shutdown.store(true, Ordering::SeqCst))
            .map_err(|e| Error::runtime(format!("cannot install the signal handler: {e}")))?;
    }
    let first = Box::new(Motion::new(&tunings[&config.default_tuning], config, 1.0 / config.loop_.rate_hz));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), Error>>();
    let wire_thread = {
        let (shared, prefix, ready_tx, loop_config) = (shared.clone(), options.prefix.clone(), ready_tx.clone(), config.loop_.clone());
        std::thread::Builder::new()
            .name("hexcue-wire".into())
            .spawn(move || {
                apply_realtime(&loop_config, false);
                wire_loop(&prefix, &shared, ready_tx)
            })
            .map_err(|e| Error::runtime(format!("cannot start the wire thread: {e}")))?
    };
    let wake = wire_thread.thread().clone();
    let rt_thread = {
        let (config, shared, options, ready_tx) = (config.clone(), shared.clone(), options.clone(), ready_tx.clone());
        std::thread::Builder::new()
            .name("hexcue-rt".into())
            .spawn(move || rt_loop(&config, &options, geometry, first, &shared, ready_tx, wake))
            .map_err(|e| Error::runtime(format!("cannot start the loop thread: {e}")))?
    };
    let control_thread = {
        let (config, shared, prefix) = (config.clone(), shared.clone(), options.prefix.clone());
        std::thread::Builder::new()
            .name("hexcue-control".into())
            .spawn(move || control::serve_control(&config, &prefix, tunings, &shared, ready_tx))
            .map_err(|e| Error::runtime(format!("cannot start the control thread: {e}")))?
    };
    for _ in 0..3 {
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                shared.shutdown.store(true, Ordering::SeqCst);
                shared.loop_done.store(true, Ordering::SeqCst);
                return Err(e);
            }
            Err(_) => return Err(Error::runtime("a daemon thread died while starting")),
        }
    }
    info!(prefix = %options.prefix, tuning = %config.default_tuning, "hexcue serving");
    let notifier = crate::systemd::Notifier::from_env();
    notifier.ready();
    let period = rt::period_ns(config.loop_.rate_hz);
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
    let control_result = control_thread.join().map_err(|_| Error::runtime("the control thread panicked"))?;
    rt_result?;
    wire_result?;
    control_result?;
    info!("parked; exiting");
    Ok(())
}

/// Real-time settings for the calling thread: the loop's, and the wire thread's (which publishes
/// right after the loop computes, so it gets the same priority and CPUs). Memory locking is
/// process-wide and done once, by the loop.
fn apply_realtime(l: &LoopConfig, lock_memory: bool) {
    if lock_memory && l.lock_memory {
        if let Err(e) = rt::lock_memory() {
            warn!("mlockall refused ({e}); running without locked memory");
        }
    }
    if l.realtime_priority > 0 {
        if let Err(e) = rt::set_realtime_priority(l.realtime_priority) {
            warn!("SCHED_FIFO {} refused ({e}); running at normal priority", l.realtime_priority);
        }
    }
    if !l.cpu_affinity.is_empty() {
        if let Err(e) = rt::set_affinity(&l.cpu_affinity) {
            warn!("CPU affinity {:?} refused ({e}); running unpinned", l.cpu_affinity);
        }
    }
}

/// At most this many missed ticks are computed after an overrun (1 s); beyond that the loop had
/// stopped, and the rest are skipped outright.
pub const MAX_CATCH_UP_TICKS: u64 = 180;

/// The loop's ports and state: one [`RtLoop::iteration`] is one tick, everything it does
/// preallocated.
pub struct RtLoop {
    pub core: MotionCore,
    aircraft: iceoryx2::port::subscriber::Subscriber<transport::Ipc, AircraftState, ()>,
    /// Woken after each tick to publish what was queued.
    wake: Option<std::thread::Thread>,
    telemetry_every: u64,
    telemetry_seq: u64,
    start_ns: u64,
    pub compute: Histogram,
    pub lateness: Histogram,
    retired: Option<Box<Motion>>,
    /// Ticks whose deadlines were missed, to be computed (not published) before the next one.
    missed: u64,
    period_ns: u64,
    // Kept alive for the ports above.
    _node: iceoryx2::node::Node<transport::Ipc>,
}

impl RtLoop {
    /// The loop's state and its aircraft subscriber; `wake` is the thread that publishes.
    pub fn new(
        config: &Config,
        prefix: &str,
        geometry: Geometry,
        first: Box<Motion>,
        auto_engage: bool,
        wake: Option<std::thread::Thread>,
    ) -> Result<RtLoop, Error> {
        let node = transport::node("hexcue-serve")?;
        let cleaned = transport::cleanup_dead_nodes(&node);
        if cleaned > 0 {
            warn!("removed the shared-memory resources of {cleaned} dead process(es)");
        }
        let aircraft = transport::subscriber(&transport::aircraft(&node, prefix)?)?;
        let start_ns = rt::now_ns();
        let settings = CoreSettings::from_config(config, auto_engage);
        let core = MotionCore::new(first, config, geometry, settings, start_ns);
        Ok(RtLoop {
            core,
            aircraft,
            wake,
            telemetry_every: (config.loop_.rate_hz / config.loop_.telemetry_rate_hz).round().max(1.0) as u64,
            telemetry_seq: 0,
            start_ns,
            compute: Histogram::default(),
            lateness: Histogram::default(),
            retired: None,
            missed: 0,
            period_ns: rt::period_ns(config.loop_.rate_hz),
            _node: node,
        })
    }

    /// One tick: control, input, pipeline, publish. No allocation, no lock, no I/O but the
    /// shared-memory ports.
    pub fn iteration(&mut self, now_ns: u64, overrun: bool, shared: &Shared) {
        // Control requests, answered within the tick.
        if let Some((id, cmd)) = shared.mailbox.pending() {
            let code = match cmd {
                command::SET_TUNING => match shared.incoming.take() {
                    Some(next) => match self.core.switch_tuning(next) {
                        Ok(()) => answer::ACCEPTED,
                        Err(back) => {
                            self.retire(back, shared);
                            answer::REFUSED_TRANSITION
                        }
                    },
                    None => answer::REFUSED_NO_TUNING,
                },
                other => self.core.command(other, now_ns),
            };
            shared.mailbox.answer(id, code);
        }
        if shared.shutdown.load(Ordering::Relaxed) && !self.core.shutting_down() {
            self.core.request_shutdown();
        }

        // The newest aircraft sample, if one came.
        // Ticks skipped after an overrun are computed, unpublished, so that the MDA and the
        // limiter keep time with the clock: the next command then moves the legs by as many ticks
        // as really elapsed, at the speeds and accelerations the limiter allowed. Their commands
        // are never sent (no burst); their sequence numbers are skipped.
        let missed = std::mem::take(&mut self.missed);
        let computed = missed.min(MAX_CATCH_UP_TICKS);
        self.core.skip_ticks(missed - computed);
        for k in (1..=computed).rev() {
            self.core.tick(now_ns.saturating_sub(k * self.period_ns), None, false);
        }

        let sample = transport::newest(&self.aircraft).map(|s| {
            (
                AircraftSample {
                    seq: s.seq,
                    time_s: s.time_s,
                    specific_force: s.specific_force_mps2.into(),
                    angular_rate: s.angular_rate_radps.into(),
                    alpha_rad: s.alpha_rad,
                    flap_deg: s.flap_deg,
                },
                s.publish_monotonic_ns,
            )
        });
        let cmd = self.core.tick(now_ns, sample.as_ref().map(|(s, t)| (s, *t)), overrun);
        shared.commands.push(cmd);

        if let Some(m) = self.core.cueing.motion.take_retired() {
            self.retire(m, shared);
        }
        if let Some(m) = self.retired.take() {
            if let Err(m) = shared.retired.put(m) {
                self.retired = Some(m);
            }
        }
        if self.core.tick_count % self.telemetry_every == 0 {
            self.publish_telemetry(now_ns, &cmd, shared);
        }
        if let Some(w) = &self.wake {
            w.unpark();
        }
        let motion = &self.core.cueing.motion;
        shared.snapshot.write(&Snapshot {
            state: cmd.state,
            status_flags: cmd.status_flags,
            tick_count: self.core.tick_count,
            overruns: self.core.overruns,
            tuning: motion.active().name,
            next_tuning: motion.incoming().map_or([0; 32], |m| m.name),
            transition_progress: motion.transition_progress(),
            last_tick_ns: now_ns,
        });
    }

    /// `n` deadlines were missed: compute those ticks before the next (see [`RtLoop::iteration`]).
    pub fn missed_ticks(&mut self, n: u64) {
        self.missed += n;
    }

    fn retire(&mut self, m: Box<Motion>, shared: &Shared) {
        if let Err(m) = shared.retired.put(m) {
            // The control thread has not collected the last one yet: keep this one until it has.
            if self.retired.is_none() {
                self.retired = Some(m);
            } else {
                // Two in flight cannot happen (a switch is refused during another); never drop
                // on this thread.
                std::mem::forget(m);
            }
        }
    }

    fn publish_telemetry(&mut self, now_ns: u64, cmd: &ActuatorCommand, shared: &Shared) {
        self.telemetry_seq += 1;
        let c = &self.core;
        let t = Telemetry {
            seq: self.telemetry_seq,
            time_s: now_ns.saturating_sub(self.start_ns) as f64 * 1e-9,
            tick_count: c.tick_count,
            compute: self.compute.percentiles(),
            lateness: self.lateness.percentiles(),
            overruns: c.overruns,
            rejected_inputs: c.cueing.validator.rejected_total(),
            stale_ticks: c.stale_ticks,
            input_age_s: cmd.input_age_s,
            state: cmd.state,
            status_flags: cmd.status_flags,
            tuning: cmd.tuning,
            params: c.cueing.motion.params(),
            perception_error_rms: c.cueing.perception.rms(),
            perception_error: c.last_cue.perception_error,
            limited_ticks: c.limited_ticks,
            pipeline_faults: c.cueing.faults,
            commands_dropped: shared.commands.overflows.load(Ordering::Relaxed) + shared.publish_failures.load(Ordering::Relaxed),
        };
        shared.telemetry.push(t);
    }
}

/// The loop thread: set up, say ready, tick on absolute deadlines until parked for shutdown.
fn rt_loop(
    config: &Config,
    options: &ServeOptions,
    geometry: Geometry,
    first: Box<Motion>,
    shared: &Shared,
    ready: std::sync::mpsc::Sender<Result<(), Error>>,
    wake: std::thread::Thread,
) -> Result<(), Error> {
    let hooks = TestHooks::from_env();
    let mut l = match RtLoop::new(config, &options.prefix, geometry, first, options.auto_engage, Some(wake.clone())) {
        Ok(l) => l,
        Err(e) => {
            let _ = ready.send(Err(Error::runtime(e.to_string())));
            shared.loop_done.store(true, Ordering::SeqCst);
            return Err(e);
        }
    };
    l.core.settings.bypass_limiter = hooks.disable_limiter;
    apply_realtime(&config.loop_, true);
    let _ = ready.send(Ok(()));
    drop(ready);

    let period = rt::period_ns(config.loop_.rate_hz);
    let mut deadline = rt::now_ns() + period;
    let mut overrun = false;
    loop {
        rt::sleep_until(deadline);
        let woke = rt::now_ns();
        l.lateness.record(woke.saturating_sub(deadline));
        l.iteration(woke, overrun, shared);
        let done = rt::now_ns();
        l.compute.record(done.saturating_sub(woke));
        if l.core.finished() {
            break;
        }
        if hooks
            .stall_loop_after_s
            .is_some_and(|s| l.core.tick_count as f64 * (period as f64 * 1e-9) > s)
        {
            loop {
                std::thread::sleep(std::time::Duration::from_secs(3600));
            }
        }
        // A late tick is counted and skipped on the wire, never made up by a burst (the next
        // iteration computes it unpublished, to keep time).
        deadline += period;
        overrun = done > deadline;
        if overrun {
            let missed = (done - deadline) / period + 1;
            deadline += missed * period;
            l.missed_ticks(missed);
        } else {
            shared.healthy_ns.store(done, Ordering::Release);
        }
    }
    shared.loop_done.store(true, Ordering::SeqCst);
    wake.unpark();
    Ok(())
}

//! The loop thread: one tick a period on absolute deadlines, the daemon's per-tick function
//! ([`MotionCore::tick`]) around the chain, and nothing else.
//!
//! Per tick: answer the control mailbox, take the newest aircraft sample (from the input thread,
//! `super::input`: the loop itself never calls into iceoryx2), compute any ticks a
//! missed deadline skipped (unpublished, so the legs keep real time), run the tick, hand the
//! command to the wire thread through a single-producer ring. No allocation, no lock, no system
//! call but the sleep.
//!
//! Waking on time: the loop wakes `loop.spin_us` before its deadline, warms its caches, and spins
//! the rest (`docs/realtime.md`). After a period's sleep on a busy machine the tick's code and data
//! have left the caches, and the first tick after it costs ten times a hot one; so before the
//! deadline the loop runs the tick on a copy of its state (the state is plain data: the copy
//! touches no heap) and throws the copy away, and takes the newest aircraft sample once. The real
//! tick at the deadline then runs hot. The thread prefaults its stack once, so that no page fault
//! waits in the tick path after `mlockall`.

use std::sync::atomic::Ordering;

use super::{Outgoing, Shared, Snapshot, TestHooks, TickTiming};
use crate::algo::platform::geometry::Geometry;
use crate::chain::core::{answer, MotionCore, Request};
use crate::chain::validate::AircraftSample;
use crate::chain::Motion;
use crate::config::Config;
use crate::error::Error;
use crate::runtime::protocol::{command, ActuatorCommand, Telemetry};
use crate::runtime::rt;

/// At most this many missed ticks are computed after an overrun (1 s at 180 Hz); beyond that the
/// loop had stopped, and the rest are skipped outright.
pub const MAX_CATCH_UP_TICKS: u64 = 180;

/// The loop's ports and state: one [`RtLoop::iteration`] is one tick, everything it does
/// preallocated.
pub struct RtLoop {
    pub core: MotionCore,
    /// How many samples the input thread had taken at the last one this loop used.
    input_count: u64,
    telemetry_every: u64,
    telemetry_seq: u64,
    start_ns: u64,
    retired: Option<Box<Motion>>,
    /// Ticks whose deadlines were missed, to be computed (not published) before the next one.
    missed: u64,
    period_ns: u64,
    /// The compute time of the last tick, for the wire's histogram.
    previous_compute_ns: u64,
    /// A copy of the core, run ahead of each deadline to warm the caches, then discarded.
    shadow: Box<MotionCore>,

    /// Test-only fault injection (inert without the `fault-injection` feature).
    pub hooks: TestHooks,
}

impl RtLoop {
    /// The loop's state, its first tuning `first`.
    pub fn new(config: &Config, geometry: Geometry, first: Box<Motion>, auto_engage: bool) -> RtLoop {
        let start_ns = rt::now_ns();
        let core = MotionCore::new(
            first,
            geometry,
            &config.chain_settings(),
            config.core_settings(auto_engage),
            start_ns,
        );
        let shadow = Box::new(core.clone());
        RtLoop {
            core,
            shadow,
            input_count: 0,
            telemetry_every: (config.loop_.rate_hz / config.loop_.telemetry_rate_hz).round().max(1.0) as u64,
            telemetry_seq: 0,
            start_ns,
            retired: None,
            missed: 0,
            period_ns: config.period_ns(),
            previous_compute_ns: 0,
            hooks: TestHooks::default(),
        }
    }

    /// One tick at `now_ns` (its deadline and its wake alike, as a test drives it).
    pub fn iteration(&mut self, now_ns: u64, overrun: bool, shared: &Shared) {
        self.tick(now_ns, now_ns, overrun, shared)
    }

    /// One tick for `deadline_ns`, woken at `woke_ns`: control, input, chain, hand-over.
    pub fn tick(&mut self, deadline_ns: u64, woke_ns: u64, overrun: bool, shared: &Shared) {
        let now_ns = woke_ns;
        // Control requests, answered within the tick.
        if let Some((id, cmd)) = shared.mailbox.pending() {
            let code = match cmd {
                command::SET_TUNING => match shared.incoming.take() {
                    Some(next) => match self.core.switch_tuning(next) {
                        Ok(displaced) => {
                            self.retire(displaced, shared);
                            answer::ACCEPTED
                        }
                        Err(back) => {
                            self.retire(back, shared);
                            answer::REFUSED_TRANSITION
                        }
                    },
                    None => answer::REFUSED_NO_TUNING,
                },
                command::ENGAGE => self.core.request(Request::Engage, now_ns),
                command::PARK => self.core.request(Request::Park, now_ns),
                command::ESTOP => self.core.request(Request::EStop, now_ns),
                command::RESET => self.core.request(Request::Reset, now_ns),
                _ => answer::REFUSED_UNKNOWN,
            };
            shared.mailbox.answer(id, code);
        }
        if shared.shutdown.load(Ordering::Relaxed) && !self.core.shutting_down() {
            self.core.request_shutdown();
        }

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

        // The newest aircraft sample, if the input thread took one since the last tick.
        let sample = self.receive(shared);
        #[allow(unused_mut)]
        let mut cmd = ActuatorCommand::from(&self.core.tick(now_ns, sample.as_ref().map(|(s, t)| (s, *t)), overrun));
        #[cfg(feature = "fault-injection")]
        if self.hooks.disable_limiter {
            self.unlimited(&mut cmd);
        }
        shared.commands.push(Outgoing {
            command: cmd,
            timing: TickTiming {
                deadline_ns,
                woke_ns,
                previous_compute_ns: self.previous_compute_ns,
                mpc_solve_ns: self.core.chain.motion.mpc_solve_s().map_or(0, |s| (s * 1e9) as u64),
            },
        });

        if let Some(m) = self.retired.take() {
            if let Err(m) = shared.retired.put(m) {
                self.retired = Some(m);
            }
        }
        if self.core.tick_count % self.telemetry_every == 0 {
            self.publish_telemetry(now_ns, &cmd, shared);
        }
        let motion = &self.core.chain.motion;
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

    /// The newest aircraft sample the input thread handed over, if it is new to the loop.
    #[inline]
    fn receive(&mut self, shared: &Shared) -> Option<(AircraftSample, u64)> {
        let s = shared.input.read();
        if s.count == 0 || s.count == self.input_count {
            return None;
        }
        self.input_count = s.count;
        Some(s.sample())
    }

    /// Ahead of the tick for `deadline_ns`: run the tick on a copy of the core with the newest
    /// sample, and throw the copy away, so that the real tick finds its code and data in the
    /// caches. No allocation: the core is plain data.
    pub fn warm(&mut self, deadline_ns: u64, shared: &Shared) {
        (*self.shadow).clone_from(&self.core);
        let s = shared.input.read();
        let sample = (s.count != 0 && s.count != self.input_count).then(|| s.sample());
        std::hint::black_box(self.shadow.tick(deadline_ns, sample.as_ref().map(|(a, t)| (a, *t)), false));
    }

    /// The compute time of the tick just run, ns: sent with the next tick's command.
    pub fn record_compute(&mut self, ns: u64) {
        self.previous_compute_ns = ns;
    }

    /// `n` deadlines were missed: compute those ticks before the next (see [`RtLoop::tick`]).
    pub fn missed_ticks(&mut self, n: u64) {
        self.missed += n;
    }

    /// The test-only bypass: the cue's leg lengths as they are, no limiter.
    #[cfg(feature = "fault-injection")]
    fn unlimited(&self, cmd: &mut ActuatorCommand) {
        let Some(tick) = self.core.last else { return };
        let g = self.core.chain.geometry();
        let previous = cmd.length_m;
        let lengths = crate::algo::platform::kinematics::leg_lengths(g, &tick.cue.pose);
        for i in 0..6 {
            cmd.speed_mps[i] += (lengths[i] - previous[i]) / self.core.chain.dt_s();
        }
        cmd.length_m = lengths;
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

    /// The loop's part of the telemetry; the wire thread adds the latency figures.
    fn publish_telemetry(&mut self, now_ns: u64, cmd: &ActuatorCommand, shared: &Shared) {
        self.telemetry_seq += 1;
        let c = &self.core;
        let t = Telemetry {
            seq: self.telemetry_seq,
            time_s: now_ns.saturating_sub(self.start_ns) as f64 * 1e-9,
            tick_count: c.tick_count,
            overruns: c.overruns,
            rejected_inputs: c.chain.validator.rejected_total(),
            stale_ticks: c.stale_ticks,
            input_age_s: cmd.input_age_s,
            state: cmd.state,
            status_flags: cmd.status_flags,
            tuning: cmd.tuning,
            params: c.chain.motion.params(),
            perception_error_rms: c.chain.perception.rms(),
            perception_error: c.last.map_or(0.0, |t| t.cue.perception_error),
            limited_ticks: c.limited_ticks,
            pipeline_faults: c.chain.faults,
            mpc_fallbacks: c.chain.mpc_fallbacks,
            commands_dropped: shared.commands.overflows.load(Ordering::Relaxed) + shared.publish_failures.load(Ordering::Relaxed),
            estops: c.estops as u32,
            vestibular_force_error_rms_mps2: c.chain.vestibular.stats.specific_force_error_rms_norm_mps2(),
            vestibular_rate_error_rms_radps: c.chain.vestibular.stats.angular_rate_error_rms_norm_degps() * crate::algo::constants::DEG,
            vestibular_false_cue_s: c.chain.vestibular.stats.false_cue_total_s(),
            ..Telemetry::default()
        };
        shared.telemetry.push(t);
    }
}

/// Touch `bytes` of this thread's stack, so that its pages are mapped (and, after `mlockall`,
/// locked) before the first tick needs them.
#[inline(never)]
fn prefault_stack(bytes: usize) {
    const PAGE: usize = 4096;
    let mut buf = [0u8; 256 * 1024];
    let n = bytes.min(buf.len());
    let mut i = 0;
    while i < n {
        // SAFETY: i < buf.len(); a volatile write the optimiser cannot remove.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
        i += PAGE;
    }
    std::hint::black_box(&buf);
}

/// Sleep until `spin_ns` before `deadline_ns`, warm the loop's caches, then spin to the deadline;
/// the time of the wake.
#[inline]
fn wait_for(deadline_ns: u64, spin_ns: u64, l: &mut RtLoop, shared: &Shared) -> u64 {
    if spin_ns > 0 {
        rt::sleep_until(deadline_ns.saturating_sub(spin_ns));
        l.warm(deadline_ns, shared);
        loop {
            let now = rt::now_ns();
            if now >= deadline_ns {
                return now;
            }
            std::hint::spin_loop();
        }
    }
    rt::sleep_until(deadline_ns);
    rt::now_ns()
}

/// The loop thread: set up, say ready, tick on absolute deadlines until parked for shutdown.
pub(super) fn run(
    config: &Config,
    options: &super::ServeOptions,
    geometry: Geometry,
    first: Box<Motion>,
    shared: &Shared,
    ready: std::sync::mpsc::Sender<Result<(), Error>>,
) -> Result<(), Error> {
    let mut l = RtLoop::new(config, geometry, first, options.auto_engage);
    l.hooks = TestHooks::from_env();
    super::apply_realtime(&config.loop_, true);
    prefault_stack(256 * 1024);
    let _ = ready.send(Ok(()));
    drop(ready);

    let period = config.period_ns();
    let spin_ns = (config.loop_.spin_us * 1e3) as u64;
    let mut deadline = rt::now_ns() + period;
    let mut overrun = false;
    loop {
        shared.next_deadline_ns.store(deadline, Ordering::Release);
        let woke = wait_for(deadline, spin_ns, &mut l, shared);
        l.tick(deadline, woke, overrun, shared);
        let done = rt::now_ns();
        l.record_compute(done.saturating_sub(woke));
        if l.core.finished() {
            break;
        }
        #[cfg(feature = "fault-injection")]
        if l.hooks
            .stall_loop_after_s
            .is_some_and(|s| l.core.tick_count as f64 * (period as f64 * 1e-9) > s)
        {
            loop {
                std::thread::sleep(std::time::Duration::from_secs(3600));
            }
        }
        // A late tick is counted and skipped on the wire, never made up by a burst (the next
        // tick computes it unpublished, to keep time).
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
    Ok(())
}

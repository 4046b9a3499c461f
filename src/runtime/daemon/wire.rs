//! The wire thread: publishes what the loop hands over, keeps the latency histograms, completes
//! and publishes the telemetry, and records the gaps between published commands.
//!
//! It wakes on its own absolute timer [`WIRE_DELAY_NS`] after each of the loop's deadlines and
//! waits (spinning, at most [`WIRE_SPIN_NS`]) for the tick's command, so the loop never makes a
//! system call to wake it. Pinned to the loop's CPU at the same priority it runs right after the
//! loop sleeps; on another CPU it picks the command up as soon as the ring has it.

use std::sync::atomic::Ordering;

use tracing::warn;

use super::{Outgoing, Shared, TickTiming};
use crate::config::Config;
use crate::error::Error;
use crate::runtime::latency::Latency;
use crate::runtime::protocol::{status_flags, ActuatorCommand, Telemetry};
use crate::runtime::{rt, transport};

/// How long after the loop's deadline the wire wakes, ns: about a tick's compute in the loop.
pub const WIRE_DELAY_NS: u64 = 20_000;

/// How long the wire waits for a tick's command after it woke, ns.
pub const WIRE_SPIN_NS: u64 = 400_000;

/// At most this many gaps are kept for the exit report.
pub const GAP_LOG_LIMIT: usize = 4096;

/// A gap between two published commands longer than this is recorded, ns.
pub const GAP_NS: u64 = 50_000_000;

/// Why the daemon published nothing for longer than [`GAP_NS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum GapCause {
    /// The loop computed late: a tick (or the catch-up after one) overran its deadline.
    Overrun = 1,
    /// The loop woke far past its deadline: it was not scheduled (stopped, or starved).
    NotScheduled = 2,
    /// The daemon was starting: the time from its start to its first command.
    Starting = 3,
    /// The loop ran on time but the wire thread published late.
    WireLate = 4,
}

impl GapCause {
    pub fn name(&self) -> &'static str {
        match self {
            GapCause::Overrun => "overrun",
            GapCause::NotScheduled => "not_scheduled",
            GapCause::Starting => "starting",
            GapCause::WireLate => "wire_late",
        }
    }
}

/// One gap between published commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PublishGap {
    pub gap_ns: u64,
    /// CLOCK_MONOTONIC when it ended (the publish that closed it).
    pub end_ns: u64,
    pub cause: GapCause,
}

/// The daemon's own view of the gaps in its output: every one over [`GAP_NS`], with its cause.
#[derive(Debug, Clone, Default)]
pub struct PublishGaps {
    start_ns: u64,
    last_publish_ns: Option<u64>,
    pub count: u64,
    pub last: Option<PublishGap>,
}

impl PublishGaps {
    /// Gaps of a daemon that started at `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        Self {
            start_ns,
            ..Default::default()
        }
    }

    /// A command was published at `now_ns`, from a tick with `timing` and `status`: the gap it
    /// closed, if one.
    pub fn published(&mut self, now_ns: u64, timing: &TickTiming, status: u32) -> Option<PublishGap> {
        let since = self.last_publish_ns.unwrap_or(self.start_ns);
        self.last_publish_ns = Some(now_ns);
        let gap_ns = now_ns.saturating_sub(since);
        if gap_ns <= GAP_NS {
            return None;
        }
        let lateness = timing.woke_ns.saturating_sub(timing.deadline_ns);
        let cause = if self.count == 0 && self.last.is_none() && since == self.start_ns {
            GapCause::Starting
        } else if lateness > GAP_NS / 2 {
            GapCause::NotScheduled
        } else if status & status_flags::DEADLINE_OVERRUN != 0 || timing.previous_compute_ns > GAP_NS / 2 {
            GapCause::Overrun
        } else {
            GapCause::WireLate
        };
        let gap = PublishGap {
            gap_ns,
            end_ns: now_ns,
            cause,
        };
        self.count += 1;
        self.last = Some(gap);
        Some(gap)
    }
}

/// The publishing side of the loop: the actuator and telemetry publishers, and the figures.
pub struct Wire {
    actuators: iceoryx2::port::publisher::Publisher<transport::Ipc, ActuatorCommand, ()>,
    telemetry: iceoryx2::port::publisher::Publisher<transport::Ipc, Telemetry, ()>,
    /// Wakes the platform drivers after each published command (`PREFIX/actuators-event`).
    published_event: transport::Notifier,
    _events: transport::EventService,
    _node: iceoryx2::node::Node<transport::Ipc>,
    /// Commands the publisher could not send (no free sample).
    pub failed: u64,
    pub compute: Latency,
    pub lateness: Latency,
    /// Input age at publish: the flight model's publish to the daemon's.
    pub input_age: Latency,
    /// An MPC tuning's solve times (docs/mpc.md), each solve once, late ones included.
    pub mpc_solve: Latency,
    pub gaps: PublishGaps,
    /// Every gap, for the exit report (bounded).
    pub gap_log: Vec<PublishGap>,
    pub published: u64,
    start_ns: u64,
}

impl Wire {
    /// Open the daemon's output services under `prefix`, for a daemon started at `start_ns`.
    pub fn new(prefix: &str, start_ns: u64) -> Result<Wire, Error> {
        let node = transport::realtime_node("hexcue-wire")?;
        let actuators = transport::retry_while_in_creation(|| transport::publisher(&transport::actuators(&node, prefix)?))?;
        let telemetry = transport::retry_while_in_creation(|| transport::publisher(&transport::telemetry(&node, prefix)?))?;
        let events = transport::retry_while_in_creation(|| transport::actuators_event(&node, prefix))?;
        let published_event = transport::notifier(&events)?;
        Ok(Wire {
            actuators,
            telemetry,
            published_event,
            _events: events,
            _node: node,
            failed: 0,
            compute: Latency::new(),
            lateness: Latency::new(),
            input_age: Latency::new(),
            mpc_solve: Latency::new(),
            gaps: PublishGaps::new(start_ns),
            gap_log: Vec::with_capacity(GAP_LOG_LIMIT),
            published: 0,
            start_ns,
        })
    }

    /// Publish everything queued, in order; how many commands went out.
    pub fn pump(&mut self, shared: &Shared) -> usize {
        let mut sent = 0;
        while let Some(Outgoing { mut command, timing }) = shared.commands.pop() {
            let now = rt::now_ns();
            command.publish_monotonic_ns = now;
            if transport::send(&self.actuators, command) {
                sent += 1;
                self.account(now, &command, &timing);
            } else {
                self.failed += 1;
                shared.publish_failures.fetch_add(1, Ordering::Relaxed);
            }
        }
        if sent > 0 {
            // On this thread, not the loop's: the notification is a syscall per listener.
            let _ = self.published_event.notify();
        }
        while let Some(mut t) = shared.telemetry.pop() {
            self.complete(&mut t);
            transport::send(&self.telemetry, t);
        }
        sent
    }

    fn account(&mut self, now: u64, command: &ActuatorCommand, timing: &TickTiming) {
        self.lateness.record(timing.woke_ns.saturating_sub(timing.deadline_ns));
        if timing.previous_compute_ns > 0 {
            self.compute.record(timing.previous_compute_ns);
        }
        // The age of fresh input only: a stale one grows without bound while the flight model is
        // silent, which is the stale flag's business, not a latency.
        if command.input_age_s >= 0.0 && command.status_flags & status_flags::INPUT_STALE == 0 {
            let at_tick = (command.input_age_s * 1e9) as u64;
            self.input_age.record(at_tick + now.saturating_sub(timing.woke_ns));
        }
        if timing.mpc_solve_ns > 0 {
            self.mpc_solve.record(timing.mpc_solve_ns);
        }
        self.published += 1;
        if let Some(gap) = self.gaps.published(now, timing, command.status_flags) {
            if self.gap_log.len() < GAP_LOG_LIMIT {
                self.gap_log.push(gap);
            }
            warn!(
                gap_ms = gap.gap_ns as f64 * 1e-6,
                cause = gap.cause.name(),
                at_s = now.saturating_sub(self.start_ns) as f64 * 1e-9,
                "no command published for more than 50 ms"
            );
        }
    }

    /// Add what only the wire knows to the loop's telemetry: the latency figures and the gaps.
    fn complete(&self, t: &mut Telemetry) {
        t.compute = self.compute.percentiles();
        t.lateness = self.lateness.percentiles();
        t.compute_p999_ns = self.compute.quantile(0.999);
        t.lateness_p999_ns = self.lateness.quantile(0.999);
        t.input_age = self.input_age.percentiles();
        t.input_age_p999_ns = self.input_age.quantile(0.999);
        t.mpc_solve = self.mpc_solve.percentiles();
        t.publish_gaps = self.gaps.count;
        if let Some(g) = self.gaps.last {
            t.last_gap_ns = g.gap_ns;
            t.last_gap_end_s = g.end_ns.saturating_sub(self.start_ns) as f64 * 1e-9;
            t.last_gap_cause = g.cause as u32;
        }
    }
}

impl Wire {
    /// The daemon's figures at exit (`serve --report`): the full histograms and every gap.
    pub fn report(&self) -> serde_json::Value {
        let rel = |ns: u64| ns.saturating_sub(self.start_ns) as f64 * 1e-9;
        let with_buckets = |l: &Latency| {
            let mut s = l.summary_us();
            s["histogram_ns"] = l.buckets();
            s
        };
        serde_json::json!({
            "commands_published": self.published,
            "publish_failures": self.failed,
            "tick_compute_us": with_buckets(&self.compute),
            "wakeup_lateness_us": with_buckets(&self.lateness),
            "input_age_us": with_buckets(&self.input_age),
            "mpc_solve_us": with_buckets(&self.mpc_solve),
            "publish_gaps": self.gap_log.iter().map(|g| serde_json::json!({
                "end_s": rel(g.end_ns), "end_monotonic_ns": g.end_ns, "gap_s": g.gap_ns as f64 * 1e-9, "cause": g.cause.name()})).collect::<Vec<_>>(),
        })
    }
}

/// The wire thread: publish each tick's command shortly after the loop's deadline, until the loop
/// is done and all is out; then, if asked, write the daemon's figures to `report`.
pub(super) fn run(
    prefix: &str,
    config: &Config,
    shared: &Shared,
    start_ns: u64,
    report: Option<&std::path::Path>,
    ready: std::sync::mpsc::Sender<Result<(), Error>>,
) -> Result<(), Error> {
    let mut wire = match Wire::new(prefix, start_ns) {
        Ok(w) => w,
        Err(e) => {
            let _ = ready.send(Err(Error::runtime(e.to_string())));
            return Err(e);
        }
    };
    let _ = ready.send(Ok(()));
    drop(ready);
    let period = config.period_ns();
    let mut handled_deadline = 0u64;
    loop {
        let deadline = shared.next_deadline_ns.load(Ordering::Acquire);
        if deadline == 0 || deadline == handled_deadline {
            // The loop has not started, or has not reached its next deadline yet (it overran, or
            // is not scheduled): look again in a quarter period.
            wire.pump(shared);
            if shared.loop_done.load(Ordering::Acquire) {
                break;
            }
            rt::sleep_until(rt::now_ns() + period / 4);
            continue;
        }
        rt::sleep_until(deadline + WIRE_DELAY_NS);
        let give_up = rt::now_ns() + WIRE_SPIN_NS;
        loop {
            if wire.pump(shared) > 0 || rt::now_ns() > give_up || shared.loop_done.load(Ordering::Acquire) {
                break;
            }
            std::hint::spin_loop();
        }
        handled_deadline = deadline;
        if shared.loop_done.load(Ordering::Acquire) {
            wire.pump(shared);
            break;
        }
    }
    if wire.failed > 0 {
        warn!("{} commands could not be published", wire.failed);
    }
    if let Some(path) = report {
        let text = serde_json::to_string_pretty(&wire.report()).unwrap_or_default();
        std::fs::write(path, text + "\n").map_err(|e| crate::error::io_error(path, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(deadline: u64, late: u64, compute: u64) -> TickTiming {
        TickTiming {
            deadline_ns: deadline,
            woke_ns: deadline + late,
            previous_compute_ns: compute,
            mpc_solve_ns: 0,
        }
    }

    #[test]
    fn gaps_are_classified_by_what_the_loop_saw() {
        let ms = 1_000_000u64;
        let mut g = PublishGaps::new(0);
        // The first command, 300 ms after start: the daemon was starting.
        assert_eq!(g.published(300 * ms, &timing(300 * ms, 0, 0), 0).unwrap().cause, GapCause::Starting);
        // On time, 5.6 ms apart: no gap.
        assert!(g.published(305 * ms, &timing(305 * ms, 0, 10_000), 0).is_none());
        // 200 ms later, and the loop woke 190 ms past its deadline: not scheduled.
        let gap = g
            .published(505 * ms, &timing(315 * ms, 190 * ms, 10_000), status_flags::DEADLINE_OVERRUN)
            .unwrap();
        assert_eq!((gap.gap_ns, gap.cause), (200 * ms, GapCause::NotScheduled));
        // 80 ms later, woken on time but flagged: the previous tick overran.
        let gap = g
            .published(585 * ms, &timing(585 * ms, 0, 75 * ms), status_flags::DEADLINE_OVERRUN)
            .unwrap();
        assert_eq!(gap.cause, GapCause::Overrun);
        // 60 ms later, the loop on time and nothing flagged: the wire was late.
        assert_eq!(
            g.published(645 * ms, &timing(640 * ms, 0, 10_000), 0).unwrap().cause,
            GapCause::WireLate
        );
        assert_eq!(g.count, 4);
        assert_eq!(g.last.unwrap().end_ns, 645 * ms);
    }
}

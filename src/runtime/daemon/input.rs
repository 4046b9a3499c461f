//! The input thread: takes the flight model's newest sample from shared memory for the loop, so
//! that the loop itself never calls into iceoryx2.
//!
//! A subscriber's `receive` also manages its connections: when a flight model (re)starts, the
//! first receive maps its data segment and may wait for the other process to finish setting it
//! up (iceoryx2's `creation_timeout`). Measured in an hour's soak here, such waits cost ~100 ms
//! after a flight model came back: on the loop they were missed ticks, and a platform watchdog
//! trip (docs/performance.md). Here they cost at most the input's freshness for those ticks: the
//! loop keeps ticking on the last sample, and a silence beyond the stale limit washes out as any
//! other.
//!
//! The thread takes the newest sample every [`INPUT_POLL_NS`] between the loop's deadlines, and
//! from [`INPUT_LEAD_NS`] before each deadline it keeps taking until the deadline, so the loop's
//! tick sees a sample at most a few microseconds older than one it would have taken itself. It
//! hands it over through a seqlock. The polls between deadlines are what make a late wake of this
//! thread harmless: with only the window before the deadline, a wake later than the lead (1 % of
//! them on the VM of docs/performance.md) left the loop the sample taken a whole period before,
//! and a command a period older than it needed to be.

use std::sync::atomic::Ordering;

use super::Shared;
use crate::chain::validate::AircraftSample;
use crate::error::Error;
use crate::runtime::protocol::AircraftState;
use crate::runtime::{rt, transport};

/// How long before the loop's deadline the input thread starts taking samples, ns: before the
/// loop's warm-up (`loop.spin_us`) needs one.
pub const INPUT_LEAD_NS: u64 = 80_000;

/// How often the input thread takes the newest sample between deadlines, ns: the most a sample
/// can have waited when this thread wakes too late for the window before a deadline.
pub const INPUT_POLL_NS: u64 = 200_000;

/// The newest sample, and how many the thread has taken (0: none yet).
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Latest {
    pub count: u64,
    pub seq: u64,
    pub time_s: f64,
    pub specific_force_mps2: [f64; 3],
    pub angular_rate_radps: [f64; 3],
    pub alpha_rad: f64,
    pub flap_deg: f64,
    pub publish_monotonic_ns: u64,
}

impl Latest {
    /// The sample as the chain takes it, and its publish time (CLOCK_MONOTONIC ns, 0: unknown).
    #[inline]
    pub fn sample(&self) -> (AircraftSample, u64) {
        let sample = AircraftSample {
            seq: self.seq,
            time_s: self.time_s,
            specific_force: self.specific_force_mps2.into(),
            angular_rate: self.angular_rate_radps.into(),
            alpha_rad: self.alpha_rad,
            flap_deg: self.flap_deg,
        };
        (sample, self.publish_monotonic_ns)
    }

    fn of(s: &AircraftState, count: u64) -> Self {
        Self {
            count,
            seq: s.seq,
            time_s: s.time_s,
            specific_force_mps2: s.specific_force_mps2,
            angular_rate_radps: s.angular_rate_radps,
            alpha_rad: s.alpha_rad,
            flap_deg: s.flap_deg,
            publish_monotonic_ns: s.publish_monotonic_ns,
        }
    }
}

/// The input thread's side: the aircraft subscriber.
pub struct Input {
    aircraft: transport::HealingSubscriber<AircraftState>,
    taken: u64,
    _node: iceoryx2::node::Node<transport::Ipc>,
}

impl Input {
    pub fn new(prefix: &str) -> Result<Input, Error> {
        let node = transport::realtime_node("hexcue-input")?;
        let cleaned = transport::cleanup_dead_nodes(&node);
        if cleaned > 0 {
            tracing::warn!("removed the shared-memory resources of {cleaned} dead process(es)");
        }
        let aircraft = transport::retry_while_in_creation(|| transport::HealingSubscriber::new(transport::aircraft(&node, prefix)?))?;
        Ok(Input {
            aircraft,
            taken: 0,
            _node: node,
        })
    }

    /// Take the newest sample, if one came, and hand it to the loop.
    pub fn take(&mut self, shared: &Shared) -> bool {
        match transport::newest(self.aircraft.get()) {
            Some(s) => {
                self.taken += 1;
                shared.input.write(&Latest::of(&s, self.taken));
                true
            }
            None => false,
        }
    }
}

/// The input thread: take samples ahead of each deadline until the loop is done.
pub(super) fn run(prefix: &str, shared: &Shared, ready: std::sync::mpsc::Sender<Result<(), Error>>) -> Result<(), Error> {
    let mut input = match Input::new(prefix) {
        Ok(i) => i,
        Err(e) => {
            let _ = ready.send(Err(Error::runtime(e.to_string())));
            return Err(e);
        }
    };
    let _ = ready.send(Ok(()));
    drop(ready);
    let mut handled = 0u64;
    while !shared.loop_done.load(Ordering::Acquire) {
        let deadline = shared.next_deadline_ns.load(Ordering::Acquire);
        let now = rt::now_ns();
        if deadline == 0 || deadline == handled {
            input.take(shared);
            rt::sleep_until(now + INPUT_POLL_NS);
            continue;
        }
        let window = deadline.saturating_sub(INPUT_LEAD_NS);
        if now < window {
            input.take(shared);
            rt::sleep_until(window.min(now + INPUT_POLL_NS));
            continue;
        }
        // Keep the newest until the deadline: a sample published in the lead still makes it.
        while rt::now_ns() < deadline {
            input.take(shared);
            std::hint::spin_loop();
        }
        input.take(shared);
        handled = deadline;
    }
    Ok(())
}

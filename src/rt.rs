//! Real-time plumbing: the monotonic clock, absolute-deadline sleep, memory locking, SCHED_FIFO
//! and CPU affinity, and a timing histogram that never allocates.
//!
//! Where the system refuses a real-time setting (no privilege, no such CPU), the caller logs a
//! warning and runs on: a soak rig without root still works, only with more jitter.

use std::time::Duration;

/// CLOCK_MONOTONIC now, ns.
#[inline]
pub fn now_ns() -> u64 {
    crate::protocol::monotonic_ns()
}

/// Sleep until the absolute CLOCK_MONOTONIC time `deadline_ns` (restarting after signals).
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: clock_nanosleep reads the timespec we own; no remainder is written for
        // TIMER_ABSTIME.
        let rc = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Lock the process's memory (current and future) so the loop never page-faults.
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: mlockall takes flags only.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

/// Give the calling thread SCHED_FIFO at `priority` (1-99).
pub fn set_realtime_priority(priority: i32) -> Result<(), String> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: pthread_self is always valid; the param struct is ours.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(rc).to_string())
    }
}

/// Pin the calling thread to `cpus`.
pub fn set_affinity(cpus: &[usize]) -> Result<(), String> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            if c >= libc::CPU_SETSIZE as usize {
                return Err(format!("CPU {c} is beyond CPU_SETSIZE"));
            }
            libc::CPU_SET(c, &mut set);
        }
        let rc = libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    }
}

/// The resident set size of process `pid`, KiB (from /proc/PID/statm).
pub fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/statm")).ok()?;
    let pages: u64 = s.split_whitespace().nth(1)?.parse().ok()?;
    // SAFETY: sysconf takes a constant.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) } as u64;
    Some(pages * page / 1024)
}

/// A log-linear histogram of durations in ns: 8 sub-buckets per power of two, up to ~2^40 ns.
/// Fixed size, no allocation; relative resolution 1/8.
#[derive(Debug, Clone)]
pub struct Histogram {
    counts: [u64; Self::BUCKETS],
    total: u64,
    max: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: [0; Self::BUCKETS],
            total: 0,
            max: 0,
        }
    }
}

impl Histogram {
    const SUB: usize = 8;
    const BUCKETS: usize = 41 * Self::SUB;

    #[inline]
    fn bucket(v: u64) -> usize {
        if v < Self::SUB as u64 {
            return v as usize;
        }
        let exp = 63 - v.leading_zeros() as usize; // v in [2^exp, 2^(exp+1))
        let sub = ((v >> (exp - 3)) & 7) as usize;
        ((exp - 2) * Self::SUB + sub).min(Self::BUCKETS - 1)
    }

    /// The upper edge of a bucket, ns.
    fn upper(bucket: usize) -> u64 {
        if bucket < Self::SUB {
            return bucket as u64;
        }
        let exp = bucket / Self::SUB + 2;
        let sub = (bucket % Self::SUB) as u64;
        ((8 + sub + 1) << (exp - 3)) - 1
    }

    #[inline]
    pub fn record(&mut self, v: u64) {
        self.counts[Self::bucket(v)] += 1;
        self.total += 1;
        self.max = self.max.max(v);
    }

    pub fn count(&self) -> u64 {
        self.total
    }

    pub fn max(&self) -> u64 {
        self.max
    }

    /// The `q`-quantile (0..1), as the upper edge of its bucket (capped by the maximum seen).
    pub fn quantile(&self, q: f64) -> u64 {
        if self.total == 0 {
            return 0;
        }
        let rank = ((q * self.total as f64).ceil() as u64).clamp(1, self.total);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Self::upper(i).min(self.max);
            }
        }
        self.max
    }

    pub fn percentiles(&self) -> crate::protocol::Percentiles {
        crate::protocol::Percentiles {
            p50_ns: self.quantile(0.5),
            p99_ns: self.quantile(0.99),
            max_ns: self.max,
        }
    }
}

/// Convert a period in Hz to ns.
pub fn period_ns(rate_hz: f64) -> u64 {
    Duration::from_secs_f64(1.0 / rate_hz).as_nanos() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles_are_within_an_eighth() {
        let mut h = Histogram::default();
        for v in 1..=10_000u64 {
            h.record(v * 100);
        }
        for (q, exact) in [(0.5, 500_000.0), (0.99, 990_000.0)] {
            let got = h.quantile(q) as f64;
            assert!(got >= exact && got <= exact * 1.125 + 1.0, "q{q}: {got} against {exact}");
        }
        assert_eq!(h.max(), 1_000_000);
        assert_eq!(h.count(), 10_000);
    }

    #[test]
    fn buckets_are_monotonic() {
        let mut last = 0;
        for v in (0..1_000_000u64).step_by(37) {
            let b = Histogram::bucket(v);
            assert!(b >= last);
            assert!(Histogram::upper(b) >= v, "{v} above the edge of its bucket");
            last = b;
        }
    }
}

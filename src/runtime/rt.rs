//! Real-time plumbing: the monotonic clock, absolute-deadline sleep, memory locking, SCHED_FIFO
//! and CPU affinity. (Latency figures are in [`crate::runtime::latency`].)
//!
//! Where the system refuses a real-time setting (no privilege, no such CPU), the caller logs a
//! warning and runs on: a soak rig without root still works, only with more jitter.

use std::time::Duration;

/// CLOCK_MONOTONIC now, ns.
#[inline]
pub fn now_ns() -> u64 {
    crate::runtime::protocol::monotonic_ns()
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

/// What a real-time process of hexcue does first: lock its memory (when `lock`) and give the
/// calling thread SCHED_FIFO `priority` (0: the normal scheduler). A refusal is a warning naming
/// `who`, and it runs on as it is.
pub fn go_realtime(who: &str, priority: i32, lock: bool) {
    if lock {
        if let Err(e) = lock_memory() {
            tracing::warn!("{who}: mlockall refused ({e}); running without locked memory");
        }
    }
    if priority > 0 {
        if let Err(e) = set_realtime_priority(priority) {
            tracing::warn!("{who}: SCHED_FIFO {priority} refused ({e}); running at normal priority");
        }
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

/// Ask the kernel to keep every CPU out of idle states slower to leave than `max_us` (the PM QoS
/// request of `/dev/cpu_dma_latency`, which `cyclictest` makes by default), for as long as the
/// returned file stays open. Refused without the privilege: the caller warns and runs on.
pub fn hold_cpu_dma_latency(max_us: i32) -> Result<std::fs::File, String> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(|e| format!("/dev/cpu_dma_latency: {e}"))?;
    f.write_all(&max_us.to_ne_bytes())
        .map_err(|e| format!("/dev/cpu_dma_latency: {e}"))?;
    Ok(f)
}

/// Convert a period in Hz to ns.
pub fn period_ns(rate_hz: f64) -> u64 {
    Duration::from_secs_f64(1.0 / rate_hz).as_nanos() as u64
}

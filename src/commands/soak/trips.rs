//! The soak's watchdog-trip table: every trip of the platform's 100 ms watchdog, the gap it
//! closed, the nearest injected event before it, what the daemon's telemetry said around it, and
//! its class (contract, "soak report, second round"):
//!
//! - `outage`: inside an injected daemon stop or kill (from its start to its end plus the
//!   watchdog and a margin): the trip is the fault working as designed;
//! - `restart`: after a daemon kill, while the new daemon was still starting (its first command,
//!   by its own telemetry, came later than the outage window allows);
//! - `daemon_late`: the daemon itself published nothing for the gap (the commands either side of it
//!   were published more than the watchdog apart), outside any injected fault;
//! - `standin_late`: the daemon published on time, but the stand-in received the commands late
//!   (it was not scheduled): the commands either side of the gap were published on time.
//!
//! - `machine_stall`: the daemon or the stand-in was late, but over the same gap the soak's machine
//!   watcher (a thread on each CPU sleeping to deadlines at a priority above every hexcue thread,
//!   the cyclictest method) was itself kept from running: without that stall the gap would have
//!   been shorter than the daemon's own 50 ms gap threshold. Nothing of hexcue's can hold a thread
//!   above its priority; the machine (the kernel, or on a VM the host taking the vCPU away) did.
//!
//! `daemon_late` and `standin_late` are unexplained by the faults injected and by the machine: the
//! soak fails on them. `machine_stall` trips are listed on their own and do not fail the soak: on a
//! real-time host (docs/realtime.md) there are none.

use serde_json::json;

/// How long after an outage's end a trip is still part of it: the watchdog (100 ms) plus the
/// first commands' way through a restarted chain.
pub const OUTAGE_MARGIN_NS: u64 = 400_000_000;

/// How long after a daemon kill's end the new daemon may still be starting.
pub const RESTART_WINDOW_NS: u64 = 3_000_000_000;

/// The platform's watchdog (contract: 100 ms).
pub const WATCHDOG_NS: u64 = 100_000_000;

/// One trip as the stand-in recorded it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trip {
    /// CLOCK_MONOTONIC of the trip, ns.
    pub time_ns: u64,
    /// Time from the last command received to the next, s (the gap the trip closed), if commands
    /// came again.
    pub gap_s: Option<f64>,
    /// CLOCK_MONOTONIC when the gap began (the last command's arrival), ns, if the stand-in said.
    /// Without it the gap is taken to begin a watchdog period before the trip, which is late by
    /// as long as the stand-in itself could not run.
    pub gap_start_ns: Option<u64>,
    /// Time between the daemon's publishing of those two commands, s, if known.
    pub publish_gap_s: Option<f64>,
}

/// How much of a gap a machine stall must cover to explain it: all but this much (the daemon's
/// own publish-gap threshold, `runtime::daemon::wire::GAP_NS`, 50 ms).
pub const UNEXPLAINED_REST_NS: u64 = 50_000_000;

/// A wake of the machine watcher later than its threshold: the thread on `cpu` could not run from
/// `woke_ns - late_ns` to `woke_ns` (CLOCK_MONOTONIC).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MachineStall {
    pub cpu: usize,
    pub woke_ns: u64,
    pub late_ns: u64,
}

impl MachineStall {
    /// How long this stall overlaps `[start, end]`, ns.
    fn overlap(&self, start: u64, end: u64) -> u64 {
        let from = self.woke_ns.saturating_sub(self.late_ns).max(start);
        self.woke_ns.min(end).saturating_sub(from)
    }
}

/// The stall that covers most of the gap a trip closed, if one covers all of it but
/// [`UNEXPLAINED_REST_NS`]. The gap began at the last command's arrival (else a watchdog period
/// before the trip) and lasted `gap_s`.
pub fn machine_stall_over(trip: &Trip, stalls: &[MachineStall]) -> Option<MachineStall> {
    let (start, end) = gap_span(trip)?;
    let best = stalls.iter().copied().max_by_key(|m| m.overlap(start, end))?;
    (best.overlap(start, end) + UNEXPLAINED_REST_NS >= end - start).then_some(best)
}

/// The gap a trip closed, `[start, end]` CLOCK_MONOTONIC ns: from the last command's arrival
/// (else a watchdog period before the trip) for `gap_s`; none when commands never came again.
fn gap_span(trip: &Trip) -> Option<(u64, u64)> {
    let gap_ns = (trip.gap_s? * 1e9) as u64;
    let start = trip.gap_start_ns.unwrap_or(trip.time_ns.saturating_sub(WATCHDOG_NS));
    Some((start, start + gap_ns))
}

/// How long the machine watcher was kept from running on each CPU over the gap a trip closed,
/// ns (its stalls over the gap, summed per CPU): the machine's share of a gap that no single
/// stall explains, shown beside the class, not part of it.
pub fn stalled_over_gap(trip: &Trip, stalls: &[MachineStall], cpus: usize) -> Option<Vec<u64>> {
    let (start, end) = gap_span(trip)?;
    let mut by_cpu = vec![0; cpus];
    for m in stalls {
        if let Some(total) = by_cpu.get_mut(m.cpu) {
            *total += m.overlap(start, end);
        }
    }
    Some(by_cpu)
}

/// One fault the soak injected.
#[derive(Debug, Clone, PartialEq)]
pub struct Injected {
    pub kind: &'static str,
    pub start_ns: u64,
    pub end_ns: u64,
}

/// What the daemon's telemetry said at one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonView {
    pub received_ns: u64,
    pub state: u32,
    pub tick_count: u64,
    pub overruns: u64,
    pub lateness_max_ns: u64,
    pub publish_gaps: u64,
    pub last_gap_ns: u64,
    pub last_gap_cause: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TripClass {
    Outage,
    Restart,
    DaemonLate,
    StandinLate,
    MachineStall,
}

impl TripClass {
    pub fn name(&self) -> &'static str {
        match self {
            TripClass::Outage => "outage",
            TripClass::Restart => "restart",
            TripClass::DaemonLate => "daemon_late",
            TripClass::StandinLate => "standin_late",
            TripClass::MachineStall => "machine_stall",
        }
    }

    /// Not explained by a fault the soak injected.
    pub fn unexplained(&self) -> bool {
        matches!(self, TripClass::DaemonLate | TripClass::StandinLate)
    }
}

/// Classify one trip against the injected faults, the daemon's telemetry and the machine
/// watcher's stalls.
pub fn classify(trip: &Trip, events: &[Injected], daemon: &[DaemonView], stalls: &[MachineStall]) -> TripClass {
    let t = trip.time_ns;
    let outage = events
        .iter()
        .filter(|e| matches!(e.kind, "daemon_stop" | "daemon_kill"))
        .any(|e| t >= e.start_ns && t <= e.end_ns + OUTAGE_MARGIN_NS);
    if outage {
        return TripClass::Outage;
    }
    let after_restart = events
        .iter()
        .filter(|e| e.kind == "daemon_kill")
        .any(|e| t > e.end_ns && t <= e.end_ns + RESTART_WINDOW_NS);
    if after_restart {
        // The new daemon's own telemetry says it was starting: its first command closed a gap.
        let starting = daemon
            .iter()
            .any(|v| v.received_ns >= t && v.received_ns <= t + RESTART_WINDOW_NS && v.last_gap_cause == 3);
        if starting {
            return TripClass::Restart;
        }
    }
    if machine_stall_over(trip, stalls).is_some() {
        return TripClass::MachineStall;
    }
    match trip.publish_gap_s {
        Some(p) if p * 1e9 <= WATCHDOG_NS as f64 => TripClass::StandinLate,
        _ => TripClass::DaemonLate,
    }
}

/// The nearest injected event that began before `t`.
pub fn nearest_before(t: u64, events: &[Injected]) -> Option<&Injected> {
    events.iter().filter(|e| e.start_ns <= t).max_by_key(|e| e.start_ns)
}

/// The daemon's view just before `t` and just after.
pub fn around(t: u64, daemon: &[DaemonView]) -> (Option<&DaemonView>, Option<&DaemonView>) {
    let before = daemon.iter().filter(|v| v.received_ns <= t).max_by_key(|v| v.received_ns);
    let after = daemon.iter().filter(|v| v.received_ns > t).min_by_key(|v| v.received_ns);
    (before, after)
}

/// The report's table: one entry a trip, times relative to `start_ns`.
pub fn table(trips: &[Trip], events: &[Injected], daemon: &[DaemonView], stalls: &[MachineStall], start_ns: u64) -> Vec<serde_json::Value> {
    let rel = |ns: u64| ns.saturating_sub(start_ns) as f64 * 1e-9;
    let view = |v: Option<&DaemonView>| {
        v.map(|v| {
            json!({"at_s": rel(v.received_ns), "state": v.state, "tick_count": v.tick_count, "overruns": v.overruns,
                   "lateness_max_us": v.lateness_max_ns as f64 / 1e3, "publish_gaps": v.publish_gaps,
                   "last_gap_ms": v.last_gap_ns as f64 / 1e6, "last_gap_cause": v.last_gap_cause})
        })
    };
    trips
        .iter()
        .map(|trip| {
            let class = classify(trip, events, daemon, stalls);
            let stall = machine_stall_over(trip, stalls);
            let cpus = stalls.iter().map(|m| m.cpu + 1).max().unwrap_or(0);
            let stalled = stalled_over_gap(trip, stalls, cpus);
            let (before, after) = around(trip.time_ns, daemon);
            json!({
                "time_s": rel(trip.time_ns),
                "gap_s": trip.gap_s,
                "gap_start_s": trip.gap_start_ns.map(rel),
                "publish_gap_s": trip.publish_gap_s,
                "class": class.name(),
                "unexplained": class.unexplained(),
                "nearest_event": nearest_before(trip.time_ns, events)
                    .map(|e| json!({"kind": e.kind, "start_s": rel(e.start_ns), "end_s": rel(e.end_ns)})),
                "machine_stall": stall.map(|m| json!({"cpu": m.cpu, "woke_s": rel(m.woke_ns), "late_ms": m.late_ns as f64 / 1e6})),
                "watcher_stalled_ms_by_cpu": stalled.map(|v| v.iter().map(|&ns| ns as f64 / 1e6).collect::<Vec<_>>()),
                "daemon_before": view(before),
                "daemon_after": view(after),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;
    const MS: u64 = 1_000_000;

    #[test]
    fn the_watchers_stalls_over_a_gap_are_summed_per_cpu() {
        // The trip at 3478.8 s of the 2026-12-15 hour with builds beside it: a 132.5 ms gap over which the two CPUs'
        // watchers stalled in turn, about 30 ms each, none long enough alone to explain it.
        let t0 = 3_478_660 * MS;
        let trip = Trip {
            time_ns: t0 + 101 * MS,
            gap_s: Some(0.1325),
            gap_start_ns: Some(t0),
            publish_gap_s: Some(0.1324),
        };
        let stall = |cpu, woke_after_start_ms: u64, late_ms: u64| MachineStall {
            cpu,
            woke_ns: t0 + woke_after_start_ms * MS,
            late_ns: late_ms * MS,
        };
        // CPU 1: 2..33 and 69..101 ms of the gap; CPU 0: 35..67 and 101..132 ms.
        let stalls = [stall(1, 33, 31), stall(0, 67, 32), stall(1, 101, 32), stall(0, 132, 31)];
        assert_eq!(machine_stall_over(&trip, &stalls), None, "no single stall covers the gap but 50 ms");
        assert_eq!(stalled_over_gap(&trip, &stalls, 2), Some(vec![63 * MS, 63 * MS]));
        let earlier = [stall(0, 10, 30)];
        assert_eq!(
            stalled_over_gap(&trip, &earlier, 2),
            Some(vec![10 * MS, 0]),
            "only the part inside the gap"
        );
        let open = Trip { gap_s: None, ..trip };
        assert_eq!(stalled_over_gap(&open, &stalls, 2), None, "a gap that never closed has no length");
    }

    fn view(at: u64, cause: u32) -> DaemonView {
        DaemonView {
            received_ns: at,
            state: 2,
            tick_count: 0,
            overruns: 0,
            lateness_max_ns: 0,
            publish_gaps: 1,
            last_gap_ns: 500 * MS,
            last_gap_cause: cause,
        }
    }

    fn events() -> Vec<Injected> {
        vec![
            Injected {
                kind: "daemon_stop",
                start_ns: 10 * S,
                end_ns: 10 * S + 300 * MS,
            },
            Injected {
                kind: "daemon_kill",
                start_ns: 20 * S,
                end_ns: 21 * S,
            },
            Injected {
                kind: "flight_model_kill",
                start_ns: 30 * S,
                end_ns: 31 * S,
            },
        ]
    }

    fn trip(t: u64, publish_gap_s: Option<f64>) -> Trip {
        Trip {
            time_ns: t,
            gap_s: Some(0.3),
            gap_start_ns: None,
            publish_gap_s,
        }
    }

    #[test]
    fn trips_inside_a_stop_or_kill_are_outages() {
        let e = events();
        assert_eq!(classify(&trip(10 * S + 100 * MS, Some(0.3)), &e, &[], &[]), TripClass::Outage);
        assert_eq!(classify(&trip(20 * S + 500 * MS, None), &e, &[], &[]), TripClass::Outage);
        // Within the margin after the end.
        assert_eq!(classify(&trip(21 * S + 350 * MS, Some(1.2)), &e, &[], &[]), TripClass::Outage);
    }

    #[test]
    fn a_late_first_command_after_a_kill_is_the_restart() {
        let e = events();
        let t = 22 * S;
        assert_eq!(classify(&trip(t, Some(1.5)), &e, &[view(t + 200 * MS, 3)], &[]), TripClass::Restart);
        // Without the daemon saying it was starting, it is the daemon's own lateness.
        assert_eq!(
            classify(&trip(t, Some(1.5)), &e, &[view(t + 200 * MS, 2)], &[]),
            TripClass::DaemonLate
        );
    }

    #[test]
    fn outside_any_fault_the_publish_times_say_whose_lateness_it_was() {
        let e = events();
        // A flight-model kill does not explain a watchdog trip: the daemon keeps publishing.
        let t = 30 * S + 500 * MS;
        // Published 5.6 ms apart but received 300 ms apart: the stand-in was late.
        assert_eq!(classify(&trip(t, Some(0.0056)), &e, &[], &[]), TripClass::StandinLate);
        // Published 300 ms apart: the daemon was.
        assert_eq!(classify(&trip(t, Some(0.3)), &e, &[], &[]), TripClass::DaemonLate);
        assert!(TripClass::StandinLate.unexplained() && TripClass::DaemonLate.unexplained());
        assert!(!TripClass::Outage.unexplained() && !TripClass::Restart.unexplained());
        assert_eq!(nearest_before(t, &e).unwrap().kind, "flight_model_kill");
        let rows = table(&[trip(t, Some(0.3))], &e, &[view(t - S, 0), view(t + S, 1)], &[], 0);
        assert_eq!(rows[0]["class"], "daemon_late");
        assert_eq!(rows[0]["nearest_event"]["kind"], "flight_model_kill");
        assert_eq!(rows[0]["daemon_after"]["last_gap_cause"], 1);
    }

    #[test]
    fn a_gap_the_machine_watcher_was_stalled_over_is_the_machines() {
        let e = events();
        // A trip at 40 s: the last command came 100 ms before, the next 105 ms after that one.
        let t = 40 * S;
        let gap_start = t - 100 * MS;
        let late = Trip {
            gap_s: Some(0.105),
            ..trip(t, Some(0.105))
        };
        let stall = |cpu, woke_after_start_ms: u64, late_ms: u64| MachineStall {
            cpu,
            woke_ns: gap_start + woke_after_start_ms * MS,
            late_ns: late_ms * MS,
        };
        // The watcher on CPU 1 could not run for 98 ms of the 105: the machine's.
        let covered = [stall(0, 30, 22), stall(1, 102, 98)];
        assert_eq!(classify(&late, &e, &[], &covered), TripClass::MachineStall);
        assert_eq!(machine_stall_over(&late, &covered).unwrap().cpu, 1);
        assert!(!TripClass::MachineStall.unexplained());
        // Stalled for 40 ms of it: 65 ms are left unexplained, over the 50 ms threshold.
        assert_eq!(classify(&late, &e, &[], &[stall(0, 50, 40)]), TripClass::DaemonLate);
        // A long stall elsewhere in time explains nothing.
        let before = MachineStall {
            cpu: 0,
            woke_ns: gap_start - 10 * MS,
            late_ns: 200 * MS,
        };
        assert_eq!(classify(&late, &e, &[], &[before]), TripClass::DaemonLate);
        // The stand-in's own lateness is the machine's too when the watcher saw it.
        let standin = Trip {
            publish_gap_s: Some(0.0056),
            ..late
        };
        assert_eq!(classify(&standin, &e, &[], &covered), TripClass::MachineStall);
        // A trip with no command after it (the end of the soak) has no gap to cover.
        let endless = Trip { gap_s: None, ..late };
        assert_eq!(classify(&endless, &e, &[], &covered), TripClass::DaemonLate);
        let rows = table(&[late], &e, &[], &covered, 0);
        assert_eq!(rows[0]["class"], "machine_stall");
        assert_eq!(rows[0]["machine_stall"]["cpu"], 1);
        assert_eq!(rows[0]["unexplained"], false);
    }

    #[test]
    fn a_trip_that_fired_late_because_the_machine_stopped_is_measured_from_the_last_command() {
        // The 1806.5 s trip of the soak of 2026-12-15: both CPUs stopped for about 160 ms, the
        // stand-in with them, so its watchdog fired only when the machine ran again, 176 ms after
        // the last command rather than 100 ms. Measured from a watchdog period before the trip,
        // the gap would reach 76 ms past the stall and count as the daemon's.
        let e = events();
        let last_command = 50 * S;
        let resumed = last_command + 168 * MS;
        let trip = Trip {
            time_ns: resumed,
            gap_s: Some(0.176),
            gap_start_ns: Some(last_command),
            publish_gap_s: Some(0.176),
        };
        let stalls = [
            MachineStall {
                cpu: 0,
                woke_ns: resumed,
                late_ns: 156 * MS,
            },
            MachineStall {
                cpu: 1,
                woke_ns: resumed + 9 * MS,
                late_ns: 171 * MS,
            },
        ];
        assert_eq!(classify(&trip, &e, &[], &stalls), TripClass::MachineStall);
        assert_eq!(machine_stall_over(&trip, &stalls).unwrap().cpu, 1);
        let guessed = Trip {
            gap_start_ns: None,
            ..trip
        };
        assert_eq!(classify(&guessed, &e, &[], &stalls), TripClass::DaemonLate);
        // The same gap with the machine running throughout stays the daemon's.
        assert_eq!(classify(&trip, &e, &[], &[]), TripClass::DaemonLate);
        let rows = table(&[trip], &e, &[], &stalls, 0);
        assert_eq!(rows[0]["gap_start_s"], 50.0);
    }
}

//! What a driver adds between the daemon's publish and the packet leaving its socket, measured
//! in-process for `hexcue bench`: a publisher and notifier stand where the daemon's wire thread
//! stands, the UDP driver process runs on its own thread exactly as `hexcue driver udp` runs it,
//! and a loopback socket receives its packets. Each sample is from just before the publish to the
//! packet's arrival at the receiver: an upper bound on publish-to-sendto (it includes the
//! loopback delivery and the receiver's wake-up).

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use iceoryx2::prelude::PortFactory;
use serde_json::json;

use super::udp::UdpDriver;
use super::udp_packet::{command_offset, COMMAND_LEN};
use super::{run, DeviceStroke, DriverOptions};
use crate::algo::platform::geometry::Geometry;
use crate::algo::platform::kinematics::leg_lengths;
use crate::chain::core::park_pose;
use crate::error::Error;
use crate::runtime::latency::Latency;
use crate::runtime::protocol::{ActuatorCommand, DaemonState};
use crate::runtime::{rt, transport};

/// The goal of issue 13: at most this much added latency at the 99th percentile, µs.
pub const GOAL_P99_US: f64 = 50.0;

/// Publish `samples` commands `period_ns` apart and time each to its packet; the percentiles, µs.
///
/// The driver runs at `priority` (SCHED_FIFO, 0: the normal scheduler), as `hexcue driver` does
/// with the same config, and the publishing side one above it, where the daemon's wire thread
/// stands: the figure is the deployed driver's, not a normal-priority thread's wake-up on a busy
/// machine.
/// `spin_us`: the driver's `--spin-us`.
pub fn bench_latency(geometry: &Geometry, samples: usize, period_ns: u64, priority: i32, spin_us: u64) -> Result<serde_json::Value, Error> {
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name("hexcue-bench-wire".into())
            .spawn_scoped(scope, || {
                let granted = priority <= 0 || rt::set_realtime_priority(priority + 1).is_ok();
                let mut figures = time_driver(geometry, samples, period_ns, if granted { priority } else { 0 }, spin_us)?;
                figures["realtime_priority"] = json!(if granted { priority } else { 0 });
                figures["spin_us"] = json!(spin_us);
                Ok(figures)
            })
            .map_err(|e| Error::runtime(format!("driver latency bench: {e}")))?
            .join()
            .map_err(|_| Error::runtime("driver latency bench: its thread panicked"))?
    })
}

fn time_driver(geometry: &Geometry, samples: usize, period_ns: u64, priority: i32, spin_us: u64) -> Result<serde_json::Value, Error> {
    let prefix = format!("hexcue-bench-driver-{}", std::process::id());
    let io = |e: std::io::Error| Error::runtime(format!("driver latency bench: {e}"));
    let receiver = UdpSocket::bind("127.0.0.1:0").map_err(io)?;
    receiver.set_read_timeout(Some(Duration::from_millis(200))).map_err(io)?;
    let to = receiver.local_addr().map_err(io)?;
    let stop = Arc::new(AtomicBool::new(false));
    let node = transport::node("hexcue-bench-wire")?;
    let actuators = transport::actuators(&node, &prefix)?;
    let events = transport::actuators_event(&node, &prefix)?;
    let publisher = transport::publisher(&actuators)?;
    let notifier = transport::notifier(&events)?;
    let driver = {
        let (g, stop, prefix) = (*geometry, stop.clone(), prefix.clone());
        std::thread::Builder::new()
            .name("hexcue-bench-driver".into())
            .spawn(move || -> Result<serde_json::Value, Error> {
                let stroke = DeviceStroke {
                    min_m: g.leg_min_m,
                    max_m: g.leg_max_m,
                };
                let mut d = UdpDriver::new(to, None, stroke).map_err(|e| Error::runtime(e.to_string()))?;
                let options = DriverOptions {
                    prefix,
                    dt_s: period_ns as f64 * 1e-9,
                    seconds: None,
                    realtime_priority: priority,
                    lock_memory: false,
                    spin_ns: spin_us * 1000,
                };
                run(&mut d, &g, &options, &stop, &mut |_| false)
            })
            .map_err(io)?
    };
    // Wait until the driver's subscriber and listener are connected.
    let start = rt::now_ns();
    while actuators.dynamic_config().number_of_subscribers() == 0 || events.dynamic_config().number_of_listeners() == 0 {
        if rt::now_ns() - start > 10_000_000_000 {
            stop.store(true, Ordering::SeqCst);
            return Err(Error::runtime("driver latency bench: the driver did not connect"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let park = park_pose(geometry);
    let lengths = leg_lengths(geometry, &park);
    // The kernel stamps each datagram as the loopback hands it to the receiving socket, inside
    // the driver's sendto: the receiver's own wake-up is then not in the figure.
    let stamped = enable_receive_timestamps(&receiver).is_ok();
    let mut to_socket = Latency::new();
    let mut to_receiver = Latency::new();
    let mut lost = 0u64;
    let warmup = 50;
    let mut buf = [0u8; 256];
    let mut next = rt::now_ns() + period_ns;
    for k in 1..=(samples + warmup) as u64 {
        rt::sleep_until(next);
        next += period_ns;
        let t0_real = realtime_ns();
        let t0 = rt::now_ns();
        // Stamped as the daemon's wire thread stamps it.
        let command = ActuatorCommand {
            seq: k,
            length_m: lengths,
            pose: park.to_array(),
            state: DaemonState::Parked as u32,
            publish_monotonic_ns: t0,
            ..ActuatorCommand::default()
        };
        transport::send(&publisher, command);
        let _ = notifier.notify();
        // The packet of this command (an older one, if any, is skipped).
        loop {
            match receive_stamped(&receiver, &mut buf) {
                Ok((n, stamp)) if n == COMMAND_LEN => {
                    let seq = u64::from_le_bytes(buf[command_offset::SEQ..command_offset::SEQ + 8].try_into().unwrap_or([0; 8]));
                    if seq == k {
                        if k > warmup as u64 {
                            to_receiver.record(rt::now_ns() - t0);
                            if let Some(at) = stamp {
                                to_socket.record(at.saturating_sub(t0_real));
                            }
                        }
                        break;
                    }
                }
                Ok(_) => {}
                Err(_) => {
                    lost += 1;
                    break;
                }
            }
        }
    }
    stop.store(true, Ordering::SeqCst);
    let _ = driver.join();
    let us = |l: &Latency| (l.quantile(0.5) as f64 * 1e-3, l.quantile(0.99) as f64 * 1e-3, l.max() as f64 * 1e-3);
    let stamped = stamped && to_socket.count() > 0;
    let headline = if stamped { &to_socket } else { &to_receiver };
    let (p50, p99, max) = us(headline);
    let wake = us(&to_receiver);
    Ok(json!({
        "samples": headline.count(),
        "lost": lost,
        "p50": p50, "p99": p99, "max": max,
        "goal_p99_us": GOAL_P99_US,
        "measured": if stamped {
            "daemon-side publish + notify to the packet's arrival in the receiving socket (the kernel's SO_TIMESTAMPNS, taken inside the driver's sendto on the loopback)"
        } else {
            "daemon-side publish + notify to the receiver's wake-up (the kernel refused SO_TIMESTAMPNS): an upper bound on publish to sendto"
        },
        "to_receiver_wakeup": {
            "p50": wake.0, "p99": wake.1, "max": wake.2,
        },
    }))
}

/// CLOCK_REALTIME now, ns: the clock of the kernel's socket timestamps.
fn realtime_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_REALTIME, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn enable_receive_timestamps(socket: &UdpSocket) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    let on: libc::c_int = 1;
    // SAFETY: the option value is a c_int we own, its size given.
    let rc = unsafe {
        libc::setsockopt(
            socket.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_TIMESTAMPNS,
            (&on as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// One datagram and the kernel's receive timestamp of it (CLOCK_REALTIME, ns), if it gave one.
fn receive_stamped(socket: &UdpSocket, buf: &mut [u8]) -> std::io::Result<(usize, Option<u64>)> {
    use std::os::fd::AsRawFd;
    let mut iov = libc::iovec {
        iov_base: buf.as_mut_ptr().cast(),
        iov_len: buf.len(),
    };
    // Room for a few control messages, aligned as cmsghdr needs.
    let mut control = [0u64; 16];
    // SAFETY: an all-zero msghdr is valid; the pointers set below point at buffers that outlive
    // the call, their lengths given.
    let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
    msg.msg_iov = &mut iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.as_mut_ptr().cast();
    msg.msg_controllen = std::mem::size_of_val(&control) as _;
    // SAFETY: the socket is open; msg describes buffers we own.
    let n = unsafe { libc::recvmsg(socket.as_raw_fd(), &mut msg, 0) };
    if n < 0 {
        return Err(std::io::Error::last_os_error());
    }
    let mut stamp = None;
    // SAFETY: the CMSG_* walk stays inside msg_control as the kernel filled it (msg_controllen).
    unsafe {
        let mut c = libc::CMSG_FIRSTHDR(&msg);
        while !c.is_null() {
            if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == libc::SCM_TIMESTAMPNS {
                let ts: libc::timespec = std::ptr::read_unaligned(libc::CMSG_DATA(c).cast());
                stamp = Some(ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64);
            }
            c = libc::CMSG_NXTHDR(&msg, c);
        }
    }
    Ok((n as usize, stamp))
}

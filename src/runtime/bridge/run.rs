//! The bridge process's loop: one UDP socket, blocking with a short timeout (so that SIGTERM is
//! seen within it, and X-Plane's silence is noticed), one datagram at a time from the socket to
//! the link to the outlet.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use tracing::{debug, info, warn};

use super::fgfdm::FgFdmConfig;
use super::generic::Format;
use super::link::{FgFdmLink, GenericLink, Link, Verdict, XPlaneLink};
use super::outlet::{BridgeReport, Outlet};
use super::xplane::XPlaneConfig;
use super::Rejection;
use crate::chain::validate::ValidationLimits;
use crate::error::Error;
use crate::runtime::{rt, transport};

/// How long one wait on the socket lasts: the longest a stop request waits, and the granularity
/// of X-Plane's silence timeout.
pub const RECEIVE_TIMEOUT: Duration = Duration::from_millis(100);

/// Largest datagram read whole: the largest UDP payload there is, so that no datagram is cut
/// short and passed for one of the right size.
const MAX_DATAGRAM: usize = 65_536;

/// Which simulator a bridge listens to, with what its packets do not say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    FgFdm(FgFdmConfig),
    XPlane { xplane: SocketAddr, config: XPlaneConfig },
    Generic(Format),
}

impl Source {
    /// The link that decodes this source.
    pub fn link(&self) -> Box<dyn Link + Send> {
        match *self {
            Source::FgFdm(c) => Box::new(FgFdmLink::new(c)),
            Source::XPlane { xplane, config } => Box::new(XPlaneLink::new(xplane, config)),
            Source::Generic(f) => Box::new(GenericLink::new(f)),
        }
    }
}

/// A bridge as `hexcue bridge` runs it.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeOptions {
    pub prefix: String,
    /// The socket's address: where the simulator sends (fgfdm, udp) or where X-Plane's replies
    /// come back to (xplane; port 0 lets the system choose).
    pub listen: SocketAddr,
    /// The daemon's input validator limits (the config's `[validation]`).
    pub limits: ValidationLimits,
    pub source: Source,
    /// SCHED_FIFO priority of the bridge's thread (0: the normal scheduler). A bridge is the
    /// input's first stage: at normal priority a busy machine delays every sample by its own
    /// wake-up (`docs/bridges.md`).
    pub realtime_priority: i32,
    /// Lock the process's memory so a sample never waits on a page fault.
    pub lock_memory: bool,
}

/// What one [`Bridge::step`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Nothing came within the receive timeout.
    Idle,
    /// A datagram came and published a sample at this CLOCK_MONOTONIC time, ns.
    Published(u64),
    /// A datagram came and published nothing (counted).
    Held,
}

/// One bridge: its socket, its link and its outlet.
pub struct Bridge {
    socket: UdpSocket,
    link: Box<dyn Link + Send>,
    outlet: Outlet,
    clock_origin_ns: u64,
    buffer: Vec<u8>,
    logged: [bool; Rejection::ALL.len()],
    restarts_logged: u64,
}

impl Bridge {
    /// Bind the socket and open the publisher. The socket blocks for at most `RECEIVE_TIMEOUT`.
    pub fn bind(options: &BridgeOptions, node: &iceoryx2::node::Node<transport::Ipc>) -> Result<Self, Error> {
        let socket =
            UdpSocket::bind(options.listen).map_err(|e| Error::runtime(format!("bridge: cannot listen on {}: {e}", options.listen)))?;
        socket
            .set_read_timeout(Some(RECEIVE_TIMEOUT))
            .map_err(|e| Error::runtime(format!("bridge: socket timeout: {e}")))?;
        let outlet = Outlet::new(node, &options.prefix, options.limits)?;
        Ok(Self::new(socket, options.source.link(), outlet))
    }

    /// A bridge on a bound socket (whose read timeout the caller set).
    pub fn new(socket: UdpSocket, link: Box<dyn Link + Send>, outlet: Outlet) -> Self {
        Self {
            socket,
            link,
            outlet,
            clock_origin_ns: rt::now_ns(),
            buffer: vec![0; MAX_DATAGRAM],
            logged: [false; Rejection::ALL.len()],
            restarts_logged: 0,
        }
    }

    /// The address the socket is bound to.
    pub fn local_addr(&self) -> Result<SocketAddr, Error> {
        self.socket
            .local_addr()
            .map_err(|e| Error::runtime(format!("bridge: socket address: {e}")))
    }

    /// The bridge's clock: seconds since it started (CLOCK_MONOTONIC).
    fn now_s(&self) -> f64 {
        rt::now_ns().saturating_sub(self.clock_origin_ns) as f64 * 1e-9
    }

    /// Send what the link has due (X-Plane's subscriptions). A failed send is logged and the
    /// bridge goes on: the simulator may not be up yet, and the link asks again.
    pub fn poll(&mut self) {
        let now = self.now_s();
        let socket = &self.socket;
        self.link.poll(now, &mut |bytes, to| {
            if let Err(e) = socket.send_to(bytes, to) {
                debug!(%to, "bridge: send failed: {e}");
            }
        });
    }

    /// Wait for one datagram (at most the receive timeout), take it, then poll the link.
    pub fn step(&mut self) -> Result<Step, Error> {
        let received = self.socket.recv_from(&mut self.buffer);
        let step = match received {
            Ok((n, from)) => {
                let now = self.now_s();
                let verdict = self.link.take(&self.buffer[..n], from, now);
                let result = self.outlet.take(verdict);
                self.log(&verdict, result, from, n);
                match result {
                    Ok(Some(at)) => Step::Published(at),
                    _ => Step::Held,
                }
            }
            // A timeout; an interrupted wait (a signal); an ICMP error from an earlier send to a
            // simulator that is not up yet, reported on this socket by some systems.
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock
                        | ErrorKind::TimedOut
                        | ErrorKind::Interrupted
                        | ErrorKind::ConnectionRefused
                        | ErrorKind::ConnectionReset
                ) =>
            {
                Step::Idle
            }
            Err(e) => return Err(Error::runtime(format!("bridge: receive: {e}"))),
        };
        self.poll();
        Ok(step)
    }

    /// The first rejection of each reason and each restart of the source at info level, the
    /// rest at debug: a misconfigured simulator shows once, a stream of bad packets does not
    /// flood the log.
    fn log(&mut self, verdict: &Verdict, result: Result<Option<u64>, Rejection>, from: SocketAddr, size: usize) {
        let name = self.link.name();
        if let Err(r) = result {
            if !std::mem::replace(&mut self.logged[r.index()], true) {
                warn!(bridge = name, %from, size, reason = r.name(), "bridge: a datagram refused ({}); later ones are counted in the report", r.hint());
            } else {
                debug!(bridge = name, %from, size, reason = r.name(), "bridge: refused");
            }
        }
        if matches!(verdict, Verdict::Foreign) {
            debug!(bridge = name, %from, "bridge: a datagram from another host than the simulator's, ignored");
        }
        let restarts = self.link.source_restarts();
        if restarts > self.restarts_logged {
            self.restarts_logged = restarts;
            info!(bridge = name, %from, restarts, "bridge: the source restarted");
        }
    }

    /// The report: the outlet's counts and the link's restarts.
    pub fn report(&self) -> BridgeReport {
        BridgeReport {
            source_restarts: self.link.source_restarts(),
            ..self.outlet.report()
        }
    }

    /// Step until `stop` is set, then let the link close (X-Plane: unsubscribe); the report.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<BridgeReport, Error> {
        self.poll();
        while !stop.load(Ordering::Relaxed) {
            self.step()?;
        }
        let socket = &self.socket;
        self.link.close(&mut |bytes, to| {
            let _ = socket.send_to(bytes, to);
        });
        Ok(self.report())
    }
}

/// Run a bridge until `stop` is set; its report.
pub fn run(options: &BridgeOptions, stop: &AtomicBool) -> Result<BridgeReport, Error> {
    rt::go_realtime("bridge", options.realtime_priority, options.lock_memory);
    let node = transport::node("hexcue-bridge")?;
    let mut bridge = Bridge::bind(options, &node)?;
    info!(
        listen = %bridge.local_addr()?,
        prefix = options.prefix,
        source = ?options.source,
        "bridge: publishing on {}",
        crate::runtime::protocol::service_name(&options.prefix, crate::runtime::protocol::AIRCRAFT_SERVICE)
    );
    bridge.run(stop)
}

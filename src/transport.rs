//! iceoryx2 plumbing shared by every process of the chain: nodes and the four services, opened or
//! created with the same settings everywhere. The aircraft and control services keep iceoryx2's
//! defaults, so a client in another language may create them first; the daemon's outputs
//! (actuators, telemetry) let a subscriber buffer up to [`SUBSCRIBER_BUFFER`] samples, so that a
//! platform or recorder that is descheduled for a few ticks loses none. Clients that open them
//! with defaults still match (an opener's unstated settings are not checked).

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{publish_subscribe, request_response};

use crate::error::Error;
pub use crate::protocol::SUBSCRIBER_BUFFER;
use crate::protocol::*;

pub type Ipc = ipc::Service;
pub type AircraftService = publish_subscribe::PortFactory<Ipc, AircraftState, ()>;
pub type ActuatorService = publish_subscribe::PortFactory<Ipc, ActuatorCommand, ()>;
pub type TelemetryService = publish_subscribe::PortFactory<Ipc, Telemetry, ()>;
pub type ControlService = request_response::PortFactory<Ipc, ControlRequest, (), ControlResponse, ()>;

fn ipc_err(what: &str, e: impl std::fmt::Debug) -> Error {
    Error::runtime(format!("iceoryx2: {what}: {e:?}"))
}

/// Quiet iceoryx2's own logger unless asked (`HEXCUE_IOX_LOG=debug`).
pub fn init_logging() {
    let level = match std::env::var("HEXCUE_IOX_LOG").as_deref() {
        Ok("trace") => LogLevel::Trace,
        Ok("debug") => LogLevel::Debug,
        Ok("info") => LogLevel::Info,
        Ok("warn") => LogLevel::Warn,
        _ => LogLevel::Error,
    };
    set_log_level(level);
}

/// A node named `name`; signals are ours to handle (SIGINT/SIGTERM park the platform first).
pub fn node(name: &str) -> Result<Node<Ipc>, Error> {
    init_logging();
    let node_name = NodeName::new(name).map_err(|e| ipc_err("node name", e))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| ipc_err("create node", e))
}

/// Remove what processes that died without cleaning up left in shared memory; the count.
pub fn cleanup_dead_nodes(node: &Node<Ipc>) -> u64 {
    node.try_cleanup_dead_nodes().cleanups
}

fn name(prefix: &str, service: &str) -> Result<ServiceName, Error> {
    ServiceName::new(&service_name(prefix, service)).map_err(|e| ipc_err("service name", e))
}

pub fn aircraft(node: &Node<Ipc>, prefix: &str) -> Result<AircraftService, Error> {
    node.service_builder(&name(prefix, AIRCRAFT_SERVICE)?)
        .publish_subscribe::<AircraftState>()
        .open_or_create()
        .map_err(|e| ipc_err("aircraft service", e))
}

/// Open the service if it exists (without stating settings, so one created by another client
/// with iceoryx2's defaults matches); else create it with a subscriber buffer of
/// [`SUBSCRIBER_BUFFER`]. Two processes creating at once: the loser opens.
fn open_or_create_buffered<T: std::fmt::Debug + ZeroCopySend + Copy>(
    node: &Node<Ipc>,
    prefix: &str,
    service: &str,
) -> Result<publish_subscribe::PortFactory<Ipc, T, ()>, Error> {
    use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeCreateError, PublishSubscribeOpenError};
    let n = name(prefix, service)?;
    for _ in 0..3 {
        match node.service_builder(&n).publish_subscribe::<T>().open() {
            Ok(s) => return Ok(s),
            Err(PublishSubscribeOpenError::DoesNotExist) => {}
            Err(e) => return Err(ipc_err(service, e)),
        }
        match node
            .service_builder(&n)
            .publish_subscribe::<T>()
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .create()
        {
            Ok(s) => return Ok(s),
            Err(PublishSubscribeCreateError::AlreadyExists) => continue,
            Err(e) => return Err(ipc_err(service, e)),
        }
    }
    Err(Error::runtime(format!(
        "iceoryx2: {service}: could neither open nor create the service"
    )))
}

pub fn actuators(node: &Node<Ipc>, prefix: &str) -> Result<ActuatorService, Error> {
    open_or_create_buffered(node, prefix, ACTUATORS_SERVICE)
}

pub fn telemetry(node: &Node<Ipc>, prefix: &str) -> Result<TelemetryService, Error> {
    open_or_create_buffered(node, prefix, TELEMETRY_SERVICE)
}

pub fn control(node: &Node<Ipc>, prefix: &str) -> Result<ControlService, Error> {
    node.service_builder(&name(prefix, CONTROL_SERVICE)?)
        .request_response::<ControlRequest, ControlResponse>()
        .open_or_create()
        .map_err(|e| ipc_err("control service", e))
}

pub fn publisher<T: std::fmt::Debug + ZeroCopySend + Copy>(
    service: &publish_subscribe::PortFactory<Ipc, T, ()>,
) -> Result<Publisher<Ipc, T, ()>, Error> {
    service.publisher_builder().create().map_err(|e| ipc_err("create publisher", e))
}

/// A subscriber with the largest buffer the service allows.
pub fn subscriber<T: std::fmt::Debug + ZeroCopySend + Copy>(
    service: &publish_subscribe::PortFactory<Ipc, T, ()>,
) -> Result<Subscriber<Ipc, T, ()>, Error> {
    let size = service.static_config().subscriber_max_buffer_size();
    service
        .subscriber_builder()
        .buffer_size(size)
        .create()
        .map_err(|e| ipc_err("create subscriber", e))
}

/// Publish one value (zero-copy: loaned in shared memory, written in place).
#[inline]
pub fn send<T: std::fmt::Debug + ZeroCopySend + Copy>(p: &Publisher<Ipc, T, ()>, value: T) -> bool {
    match p.loan_uninit() {
        Ok(sample) => sample.write_payload(value).send().is_ok(),
        Err(_) => false,
    }
}

/// Drain a subscriber and return the newest value, if any came.
#[inline]
pub fn newest<T: std::fmt::Debug + ZeroCopySend + Copy>(s: &Subscriber<Ipc, T, ()>) -> Option<T> {
    let mut last = None;
    while let Ok(Some(sample)) = s.receive() {
        last = Some(*sample.payload());
    }
    last
}

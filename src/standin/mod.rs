//! Stand-ins for the processes beside the daemon: a flight model that replays a scenario in real
//! time, and a software platform that takes the actuator commands as hardware would.

pub mod flight_model;
pub mod platform;

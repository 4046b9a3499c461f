//! The UTIAS FRS hexapod: geometry, kinematics, actuator limits and the safety limiter.

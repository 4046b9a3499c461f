//! In-process tests: the algorithms against the thesis and physics, the files, the offline commands.
//! (One test crate: fewer, larger test crates link faster.)

#[path = "../common/mod.rs"]
mod common;

mod architecture;
mod bridge_bytes;
mod bridge_common;
mod bridge_fgfdm;
mod bridge_generic;
mod bridge_no_panic;
mod bridge_xplane;
mod bridge_xplane_loopback;
mod buffet;
mod config_errors;
mod experiment_bradley_terry;
mod experiment_mpc;
mod experiment_run;
mod experiment_thesis;
mod fidelity_regions;
mod fidelity_response;
mod input_errors;
mod mda_adaptation_step;
mod mda_all_tunings;
mod mda_floor;
mod mda_numerics;
mod mda_settle;
mod mda_surge_step;
mod mda_tuning_keys;
mod mda_washout;
mod mpc;
mod omct;
mod pipeline_fault;
mod platform_geometry;
mod platform_kinematics;
mod platform_limiter;
mod protocol_layout;
mod recording_format;
mod replay_platform;
mod replay_pose_consistency;
mod report;
mod scenario_tunings;
mod scenarios;
mod thesis_adaptation_fidelity;
mod thesis_body_frame;
mod thesis_results_doc;
mod tune;

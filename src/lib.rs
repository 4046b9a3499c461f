//! hexcue: a hard-real-time motion-platform server for the UTIAS adaptive washout (Ko, 2012).
//!
//! The modules follow the parts of the thesis: [`frames`] (Section 3.3), [`filters`], the motion
//! drive algorithms in [`mda`] (Chapters 3, 5 and 6), the stall [`buffet`] (Section 7.1.2,
//! Appendix B), the hexapod in [`platform`], and the paired-comparison analysis in
//! [`experiment`] (Section 7.2).

pub mod bench;
pub mod buffet;
pub mod config;
pub mod constants;
pub mod ctl;
pub mod daemon;
pub mod demo;
pub mod error;
pub mod experiment;
pub mod fidelity;
pub mod filters;
pub mod frames;
pub mod handover;
pub mod mda;
pub mod perception;
pub mod pipeline;
pub mod platform;
pub mod plots;
pub mod protocol;
pub mod replay;
pub mod report;
pub mod rt;
pub mod scenario;
pub mod soak;
pub mod standin;
pub mod systemd;
pub mod transport;
pub mod tuning;
pub mod validate;

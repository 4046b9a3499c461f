//! Configuration files: the reader every file goes through, and the daemon's config.

pub mod document;

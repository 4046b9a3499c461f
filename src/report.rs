//! `hexcue report`: one HTML page comparing tunings on a scenario.

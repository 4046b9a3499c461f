//! `hexcue record --out FILE [--seconds S] [--prefix P]`: the aircraft, actuator and telemetry
//! streams of a running chain, from shared memory to a file ([`format`]), with the time each
//! sample was received.
//!
//! Two threads, so that a slow disk never makes the recorder miss a sample: the receiving thread
//! polls the three subscribers every millisecond and seals a chunk each second; the writing thread
//! writes each chunk with one write and makes it durable. Between them a queue of a few chunks
//! bounds the memory: should the disk fall further behind, whole chunks are dropped and counted
//! (the next chunk says how many records), never queued without bound.

pub mod format;
pub mod replay;

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::mpsc;
use std::time::Duration;

use serde_json::json;

use crate::commands::args::say;
use crate::error::Error;
use crate::runtime::protocol::monotonic_ns;
use crate::runtime::transport;
use format::{ChunkBuilder, Record, Writer};

/// A chunk is sealed after this long, so a killed recorder loses at most about this much.
pub const CHUNK_NS: u64 = 1_000_000_000;
/// Sealed chunks waiting for the disk: beyond this, chunks are dropped (bounded memory).
pub const QUEUE_CHUNKS: usize = 8;

/// What a recording run saw.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counts {
    pub aircraft: u64,
    pub actuators: u64,
    pub telemetry: u64,
    pub chunks: u64,
    pub dropped_records: u64,
}

/// Record `prefix` into `out` until `stop` is set or `seconds` have passed.
pub fn record(
    prefix: &str,
    out: &std::path::Path,
    seconds: Option<f64>,
    tick_period_ns: u64,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(Counts, u64), Error> {
    let node = transport::node("hexcue-record")?;
    let mut aircraft = transport::HealingSubscriber::new(transport::aircraft(&node, prefix)?)?;
    let mut actuators = transport::HealingSubscriber::new(transport::actuators(&node, prefix)?)?;
    let mut telemetry = transport::HealingSubscriber::new(transport::telemetry(&node, prefix)?)?;
    let mut writer = Writer::create(out, &format::header_json(prefix, tick_period_ns))?;

    let (tx, rx) = mpsc::sync_channel::<Vec<u8>>(QUEUE_CHUNKS);
    let disk = std::thread::Builder::new()
        .name("hexcue-record-disk".into())
        .spawn(move || -> Result<u64, Error> {
            for chunk in rx {
                writer.write_chunk(&chunk)?;
            }
            Ok(writer.bytes)
        })
        .map_err(|e| Error::runtime(format!("cannot start the recorder's disk thread: {e}")))?;

    // The lowest real-time priority: above every ordinary process, so that a busy machine does not
    // make the recorder miss samples, and below the daemon's loop and the drivers. Without the
    // privilege the recorder runs as it is.
    let _ = crate::runtime::rt::set_realtime_priority(1);

    let start = monotonic_ns();
    let end = seconds.map(|s| start + (s * 1e9) as u64);
    let mut counts = Counts::default();
    let mut chunk = ChunkBuilder::with_capacity(128 << 10);
    let mut dropped: u64 = 0;
    let mut disk_failed = false;
    loop {
        let now = monotonic_ns();
        while let Ok(Some(s)) = aircraft.get().receive() {
            chunk.push(&Record::Aircraft(monotonic_ns(), *s.payload()));
            counts.aircraft += 1;
        }
        while let Ok(Some(s)) = actuators.get().receive() {
            chunk.push(&Record::Actuators(monotonic_ns(), *s.payload()));
            counts.actuators += 1;
        }
        while let Ok(Some(s)) = telemetry.get().receive() {
            chunk.push(&Record::Telemetry(monotonic_ns(), *s.payload()));
            counts.telemetry += 1;
        }
        let finished = stop.load(Ordering::SeqCst) || end.is_some_and(|e| now >= e);
        let due = chunk.first_ns().is_some_and(|t| now.saturating_sub(t) >= CHUNK_NS);
        if (due || finished) && !chunk.is_empty() {
            let records = chunk.len() as u64;
            let sealed = chunk.seal(dropped.min(u32::MAX as u64) as u32);
            match tx.try_send(sealed) {
                Ok(()) => {
                    counts.chunks += 1;
                    counts.dropped_records += dropped;
                    dropped = 0;
                }
                Err(mpsc::TrySendError::Full(_)) => dropped += records,
                Err(mpsc::TrySendError::Disconnected(_)) => {
                    disk_failed = true;
                    break;
                }
            }
        }
        if finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    drop(tx);
    let bytes = disk.join().map_err(|_| Error::runtime("the recorder's disk thread panicked"))??;
    if disk_failed {
        return Err(Error::runtime("the recorder's disk thread stopped"));
    }
    counts.dropped_records += dropped;
    Ok((counts, bytes))
}

/// `hexcue record`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording file to write (replaced if it exists).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Stop after this many seconds (default: at SIGINT or SIGTERM).
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    #[command(flatten)]
    pub prefix: crate::commands::PrefixArg,
    #[command(flatten)]
    pub config: crate::commands::ConfigArg,
}

pub fn main(a: &Args) -> Result<(), Error> {
    let config = a.config.load()?;
    let prefix = a.prefix.resolve(&config);
    if let Some(s) = a.seconds {
        if !(s > 0.0 && s.is_finite()) {
            return Err(
                crate::error::InputError::new("command line", "expected a positive number of seconds")
                    .field("--seconds")
                    .into(),
            );
        }
    }
    let stop = crate::commands::stop_flag()?;
    say(&format!("recording prefix {prefix} into {}", a.out.display()));
    let (counts, bytes) = record(&prefix, &a.out, a.seconds, config.period_ns(), &stop)?;
    crate::commands::say_json(&json!({
        "file": a.out.display().to_string(),
        "bytes": bytes,
        "chunks": counts.chunks,
        "records": {"aircraft": counts.aircraft, "actuators": counts.actuators, "telemetry": counts.telemetry},
        "dropped_records": counts.dropped_records,
    }));
    Ok(())
}

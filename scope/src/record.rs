//! `--record FILE.mcap`: every period the viewer receives, in MCAP, on a thread of its own.
//!
//! Encoding: the `ros2msg` schema with CDR messages of [`crate::cdr`] (Foxglove, Lichtblick and
//! PlotJuggler read it). Chunks are uncompressed (the `mcap` crate without its C compressors)
//! and closed every [`CHUNK_BYTES`], each with its message index, so a tool can seek.
//!
//! The file is written as `.NAME.partial-PID` beside FILE and renamed when the recording ends.
//! A write that fails (the disk is full) ends the recording cleanly: the file is cut back to
//! the end of its last complete chunk and closed with a data-end record and a footer, so it is
//! a valid MCAP of every period up to that chunk; the viewer and the run go on.

use crate::cdr;
use crate::hub::{Encoded, Outlet};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Uncompressed bytes of messages per chunk.
pub const CHUNK_BYTES: usize = 1 << 20;
/// Samples the recorder's queue holds before the reader drops (and counts) them: 5 s at 10 kHz.
pub const QUEUE: usize = 50_000;

/// How a recording ended.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub path: PathBuf,
    /// Periods written.
    pub messages: u64,
    /// First and last period written.
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// Periods missing between the first and the last (the viewer fell behind the loop).
    pub gaps: u64,
    /// Samples the reader could not hand over (the recorder fell behind the disk).
    pub dropped: u64,
    /// Why it stopped early (a write error), with the periods the file still holds.
    pub cut_short: Option<String>,
}

/// A recording under way.
pub struct Recorder {
    handle: JoinHandle<Result<Recorded>>,
    dropped: Arc<AtomicU64>,
}

/// Checks `--record` before anything starts: refused if it exists (without `overwrite`), or if
/// its directory does not.
pub fn check_target(path: &Path, overwrite: bool) -> Result<()> {
    if path.exists() && !overwrite {
        bail!(
            "--record {}: the file exists; refused (pass --overwrite to replace it)",
            path.display()
        );
    }
    if path.is_dir() {
        bail!("--record {}: is a directory", path.display());
    }
    let dir = parent_of(path);
    if !dir.is_dir() {
        bail!(
            "--record {}: directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    Ok(())
}

fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn partial_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording.mcap".into());
    parent_of(path).join(format!(".{name}.partial-{}", std::process::id()))
}

/// A file that knows how much of it is written: the writer's position after each write that
/// succeeded.
struct Tracked {
    file: File,
    pos: Arc<AtomicU64>,
}

impl Write for Tracked {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.file.write(buf)?;
        self.pos.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

impl Seek for Tracked {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        let p = self.file.seek(to)?;
        self.pos.store(p, Ordering::Relaxed);
        Ok(p)
    }
}

/// MCAP's magic, and the records that close a data section with no summary.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";
fn closing_records() -> Vec<u8> {
    let mut v = Vec::new();
    // Data End (0x0F): the data section's CRC, 0 = not computed.
    v.push(0x0F);
    v.extend_from_slice(&4u64.to_le_bytes());
    v.extend_from_slice(&0u32.to_le_bytes());
    // Footer (0x02): no summary section, no summary offsets, no CRC.
    v.push(0x02);
    v.extend_from_slice(&20u64.to_le_bytes());
    v.extend_from_slice(&[0u8; 20]);
    v.extend_from_slice(MAGIC);
    v
}

/// What the recording states about itself (an MCAP metadata record `maglev-scope`).
pub struct About {
    pub run_id: String,
}

impl Recorder {
    /// Creates the file and starts the recorder; returns it and the queue the reader feeds.
    pub fn start(path: &Path, overwrite: bool, about: About) -> Result<(Self, Outlet)> {
        check_target(path, overwrite)?;
        let partial = partial_path(path);
        let file = File::create(&partial)
            .with_context(|| format!("cannot create {}", partial.display()))?;
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(None)
            .profile("ros2")
            .library(format!("maglev-scope {}", env!("CARGO_PKG_VERSION")));
        let pos = Arc::new(AtomicU64::new(0));
        let mut writer = opts
            .create(Tracked {
                file,
                pos: pos.clone(),
            })
            .with_context(|| format!("cannot write {}", partial.display()))?;
        let schema = writer
            .add_schema(cdr::SCHEMA_NAME, "ros2msg", cdr::schema().as_bytes())
            .context("cannot write the schema")?;
        let channel = writer
            .add_channel(schema, cdr::TOPIC, "cdr", &BTreeMap::new())
            .context("cannot write the channel")?;
        let (tx, rx) = sync_channel(QUEUE);
        let dropped = Arc::new(AtomicU64::new(0));
        let target = path.to_path_buf();
        let d = dropped.clone();
        let handle = std::thread::Builder::new()
            .name("mcap".into())
            .spawn(move || record(writer, &pos, channel, rx, &partial, &target, about, &d))
            .context("cannot start the recorder")?;
        Ok((
            Self {
                handle,
                dropped: dropped.clone(),
            },
            Outlet { tx, dropped },
        ))
    }

    /// Waits for the recording to end (its queue closed) and renames it into place.
    pub fn finish(self) -> Result<Recorded> {
        let _ = &self.dropped;
        match self.handle.join() {
            Ok(r) => r,
            Err(_) => bail!("the recorder panicked"),
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn record(
    mut writer: mcap::Writer<Tracked>,
    pos: &AtomicU64,
    channel: u16,
    rx: Receiver<Arc<Encoded>>,
    partial: &Path,
    target: &Path,
    about: About,
    dropped: &AtomicU64,
) -> Result<Recorded> {
    let mut out = Recorded {
        path: target.to_path_buf(),
        messages: 0,
        first_seq: None,
        last_seq: None,
        gaps: 0,
        dropped: 0,
        cut_short: None,
    };
    // After the header, schema and channel: a file cut back to here is still valid.
    let mut good = (0u64,);
    let mut in_chunk = 0usize;
    let mut failed: Option<String> = None;
    let (mut msgs_at_good, mut last_at_good) = (0u64, None);
    if let Err(e) = writer.flush() {
        failed = Some(error_chain(&e));
    } else {
        good.0 = pos.load(Ordering::Relaxed);
    }
    while failed.is_none() {
        let Ok(m) = rx.recv() else { break };
        if let Some(last) = out.last_seq {
            if m.seq > last + 1 {
                out.gaps += m.seq - last - 1;
            }
        }
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: m.seq as u32,
            log_time: m.log_time_ns,
            publish_time: m.publish_time_ns,
        };
        if let Err(e) = writer.write_to_known_channel(&header, &m.data) {
            failed = Some(error_chain(&e));
            break;
        }
        out.first_seq.get_or_insert(m.seq);
        out.last_seq = Some(m.seq);
        out.messages += 1;
        in_chunk += m.data.len();
        if in_chunk >= CHUNK_BYTES {
            in_chunk = 0;
            match writer.flush() {
                Ok(()) => {
                    good.0 = pos.load(Ordering::Relaxed);
                    msgs_at_good = out.messages;
                    last_at_good = out.last_seq;
                }
                Err(e) => failed = Some(error_chain(&e)),
            }
        }
    }
    out.dropped = dropped.load(Ordering::Relaxed);
    match failed {
        None => {
            let mut meta = BTreeMap::new();
            meta.insert("run_id".to_string(), about.run_id.clone());
            meta.insert("periods".to_string(), out.messages.to_string());
            meta.insert(
                "missing_periods".to_string(),
                (out.gaps + out.dropped).to_string(),
            );
            let r = writer
                .write_metadata(&mcap::records::Metadata {
                    name: "maglev-scope".into(),
                    metadata: meta,
                })
                .and_then(|()| writer.finish().map(|_| ()));
            match r {
                Ok(()) => {
                    let t = writer.into_inner();
                    t.file.sync_all().context("cannot sync the recording")?;
                }
                Err(e) => {
                    let why = error_chain(&e);
                    cut_back(writer, good.0, partial, &why)?;
                    out.messages = msgs_at_good;
                    out.last_seq = last_at_good;
                    out.cut_short = Some(why);
                }
            }
        }
        Some(why) => {
            // Whatever is still queued is not written; the reader's queue closes with us.
            drop(rx);
            cut_back(writer, good.0, partial, &why)?;
            out.messages = msgs_at_good;
            out.last_seq = last_at_good;
            if msgs_at_good == 0 {
                out.first_seq = None;
            }
            out.cut_short = Some(why);
        }
    }
    std::fs::rename(partial, target).with_context(|| {
        format!(
            "cannot rename {} to {}",
            partial.display(),
            target.display()
        )
    })?;
    Ok(out)
}

/// Ends a recording whose write failed: the file cut back to the end of its last complete
/// chunk (`good`), then closed as a valid MCAP without a summary.
fn cut_back(writer: mcap::Writer<Tracked>, good: u64, partial: &Path, why: &str) -> Result<()> {
    let mut t = writer.into_inner();
    let end = good.max(MAGIC.len() as u64);
    t.file
        .set_len(end)
        .and_then(|()| t.file.seek(SeekFrom::Start(end)).map(|_| ()))
        .and_then(|()| t.file.write_all(&closing_records()))
        .and_then(|()| t.file.sync_all())
        .with_context(|| {
            format!(
                "the recording failed ({why}) and {} could not be closed",
                partial.display()
            )
        })
}

/// An error with its causes ("I/O error: No space left on device"): the MCAP writer's own
/// message alone does not say what the disk said.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s += &format!(": {c}");
        cause = c.source();
    }
    s
}

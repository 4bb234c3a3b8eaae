//! The time history written off the real-time thread.
//!
//! The loop's rows go into fixed chunks allocated and touched before the loop starts; a full
//! chunk is handed to a writer thread, which writes it and hands it back. The real-time thread
//! never makes a system call for the CSV, never allocates, and never touches a new page: a
//! buffered file writer on the loop would stall it for the whole flush, and its buffer's pages,
//! touched for the first time minutes into the run, read as memory growth.

use std::io::{self, Write};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Chunk size and count: 1 MB in circulation, a few seconds of rows at 1 kHz even when every
/// period is recorded, so the loop only waits for a disk that is seconds behind.
const CHUNK: usize = 64 * 1024;
const CHUNKS: usize = 16;

pub struct Spool<W: Write + Send + 'static> {
    chunk: Vec<u8>,
    to_writer: Option<SyncSender<Vec<u8>>>,
    spares: Receiver<Vec<u8>>,
    writer: Option<JoinHandle<io::Result<W>>>,
    /// Times the loop had to wait for the writer to hand a chunk back.
    pub waits: u64,
}

fn touched_chunk() -> Vec<u8> {
    let mut c = Vec::with_capacity(CHUNK);
    // Write every page now (a zeroed allocation may be left untouched by the kernel).
    c.resize(CHUNK, 0xA5);
    std::hint::black_box(&mut c);
    c.clear();
    c
}

impl<W: Write + Send + 'static> Spool<W> {
    pub fn new(mut out: W) -> io::Result<Self> {
        let (to_writer, chunks) = sync_channel::<Vec<u8>>(CHUNKS);
        let (to_loop, spares) = sync_channel::<Vec<u8>>(CHUNKS);
        for _ in 1..CHUNKS {
            to_loop.send(touched_chunk()).expect("fresh channel");
        }
        let writer = std::thread::Builder::new()
            .name("timeseries".into())
            .spawn(move || {
                maglev_shared::rt::lower_this_thread();
                for mut c in chunks {
                    out.write_all(&c)?;
                    c.clear();
                    // The loop may be gone (it failed): then the chunk is simply dropped.
                    let _ = to_loop.send(c);
                }
                out.flush()?;
                Ok(out)
            })?;
        Ok(Self {
            chunk: touched_chunk(),
            to_writer: Some(to_writer),
            spares,
            writer: Some(writer),
            waits: 0,
        })
    }

    /// Hands the current chunk to the writer and takes a spare (waiting only if none is back).
    fn ship(&mut self) -> io::Result<()> {
        let next = match self.spares.try_recv() {
            Ok(c) => c,
            Err(_) => {
                self.waits += 1;
                match self.spares.recv() {
                    Ok(c) => c,
                    Err(_) => return Err(self.writer_error()),
                }
            }
        };
        let full = std::mem::replace(&mut self.chunk, next);
        let sent = self.to_writer.as_ref().map(|tx| tx.send(full));
        match sent {
            Some(Ok(())) => Ok(()),
            _ => Err(self.writer_error()),
        }
    }

    /// Closes the channel and waits for the writer: the output, or why the writer stopped.
    fn join(&mut self) -> io::Result<W> {
        self.to_writer = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(io::Error::other("the time-history writer panicked")),
            None => Err(io::Error::other("the time-history writer stopped")),
        }
    }

    /// The writer thread has stopped: its error, the reason the loop cannot go on recording.
    fn writer_error(&mut self) -> io::Error {
        self.join()
            .err()
            .unwrap_or_else(|| io::Error::other("the time-history writer stopped"))
    }

    /// Ships what is left, waits for the writer and returns the output, flushed.
    pub fn finish(mut self) -> io::Result<W> {
        if !self.chunk.is_empty() {
            self.ship()?;
        }
        self.join()
    }
}

impl<W: Write + Send + 'static> Write for Spool<W> {
    fn write(&mut self, mut buf: &[u8]) -> io::Result<usize> {
        let n = buf.len();
        while !buf.is_empty() {
            if self.chunk.len() == CHUNK {
                self.ship()?;
            }
            let take = (CHUNK - self.chunk.len()).min(buf.len());
            self.chunk.extend_from_slice(&buf[..take]);
            buf = &buf[take..];
        }
        Ok(n)
    }

    /// Hands the rows so far to the writer (without waiting for the disk).
    fn flush(&mut self) -> io::Result<()> {
        if self.chunk.is_empty() {
            return Ok(());
        }
        self.ship()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_byte_arrives_in_order_across_chunks() {
        let mut s = Spool::new(Vec::new()).unwrap();
        let mut expected = Vec::new();
        for i in 0..400_000u32 {
            let line = format!("{i},{}\n", i as f64 * 0.5);
            s.write_all(line.as_bytes()).unwrap();
            expected.extend_from_slice(line.as_bytes());
        }
        assert!(
            expected.len() > 3 * CHUNK * CHUNKS,
            "spans many rounds of the chunks"
        );
        assert_eq!(s.finish().unwrap(), expected);
    }

    struct Failing;
    impl Write for Failing {
        fn write(&mut self, _: &[u8]) -> io::Result<usize> {
            Err(io::Error::other("disk full"))
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_failing_disk_is_an_error_for_the_loop_not_lost_rows() {
        let mut s = Spool::new(Failing).unwrap();
        let row = [b'x'; 1000];
        let mut result = Ok(());
        for _ in 0..(CHUNK * (CHUNKS + 2)) / row.len() {
            result = s.write_all(&row);
            if result.is_err() {
                break;
            }
        }
        let err = result.err().or_else(|| s.finish().err()).expect("an error");
        assert!(err.to_string().contains("disk full"), "{err}");
    }
}
